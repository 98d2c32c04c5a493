"""`SimConfig.collide_every`: the narrow phase runs on every k-th physics step of a policy step,
and the solver keeps the last contact set in between."""

import pytest

from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew
from warp_nutbolt.sim.simulator import Simulator


def _counted(sim: Simulator) -> list[int]:
    calls = []
    collide = sim.collision.collide

    def counting(state, contacts, *args, **kwargs):
        calls.append(1)
        return collide(state, contacts, *args, **kwargs)

    sim.collision.collide = counting
    return calls


@pytest.mark.parametrize("every, runs", [(None, 6), (1, 6), (2, 3), (3, 2), (4, 2), (6, 1)])
def test_the_narrow_phase_runs_ceil_substeps_over_k_times_a_policy_step(every, runs):
    sim = Simulator(SimConfig(worlds=1, substeps=6, collide_every=every, graph_capture=False))
    calls = _counted(sim)
    for _ in range(3):
        sim.step()
    assert len(calls) == 3 * runs  # ceil(6 / k): on substeps 0, k, 2k, ...


def test_a_grasp_turns_the_nut_with_the_narrow_phase_on_every_second_substep():
    """The demo turns the nut through finger contact alone (tests/test_demo.py): with the contact
    set kept between narrow-phase runs the pads still grip, and the nut turns as far as with the
    narrow phase on every substep, rising one pitch per turn."""
    turns = {}
    for every in (1, 2):
        sim = Simulator(SimConfig(worlds=1, collide_every=every))
        result = ScriptedUnscrew(sim, DemoPlan(grasps=1)).run()
        turns[every] = result["turns"]
        assert abs(result["rise_per_turn_mm"] - 2.0) < 0.04
    assert 0.4 < turns[1] <= 0.5 + 1e-3  # half a turn a grasp; the pads may slip a little
    assert abs(turns[2] - turns[1]) < 0.02


@pytest.mark.parametrize(
    "thread, substeps, every, interval",
    [("helix", 6, None, 1), ("sdf", 6, None, 2), ("sdf", 1, None, 1), ("sdf", 3, None, 2), ("sdf", 6, 1, 1), ("helix", 6, 3, 3)],
)
def test_unset_collide_every_is_the_thread_models_default_within_the_substeps(thread, substeps, every, interval):
    """None takes the thread's registry default (sdf: 2, from the sdf study; helix: 1), never more
    than the policy step's substeps; a value given is kept as it is."""
    cfg = SimConfig(thread=thread, device="cuda" if thread == "sdf" else "cpu", substeps=substeps, collide_every=every)
    assert cfg.collision_interval == interval


@pytest.mark.parametrize("every", [0, 7, 1.5, True])
def test_collide_every_outside_one_to_substeps_is_refused(every):
    with pytest.raises(ConfigError, match="collide_every"):
        SimConfig(substeps=6, collide_every=every)
