"""A thread model is one class and one registry entry; the simulator drives it through the
ThreadModel interface alone."""

import numpy as np
import pytest

from warp_nutbolt.config.sim import ConfigError, SimConfig
from warp_nutbolt.sim.thread_models import REGISTRY, ThreadModelEntry
from warp_nutbolt.sim.thread_models.helix import HelixThread


class CountingThread(HelixThread):
    """The helix model, counting the calls the simulator makes."""

    def __init__(self, sim):
        self.calls = {"after_physics_step": 0, "after_reset": 0}
        super().__init__(sim)

    def after_physics_step(self, state, dt):
        self.calls["after_physics_step"] += 1
        super().after_physics_step(state, dt)

    def after_reset(self, reset):
        self.calls["after_reset"] += 1
        super().after_reset(reset)


def test_a_registered_model_is_driven_through_the_interface(monkeypatch):
    from warp_nutbolt.sim.simulator import Simulator

    monkeypatch.setitem(REGISTRY, "counting", ThreadModelEntry(__name__, "CountingThread"))
    cfg = SimConfig(worlds=2, device="cpu", thread="counting", graph_capture=False)
    sim = Simulator(cfg)
    assert isinstance(sim.thread, CountingThread)
    assert sim.thread.calls["after_physics_step"] == 1  # the start-up call that switches friction on
    sim.step()
    sim.step()
    assert sim.thread.calls["after_physics_step"] == 1 + 2 * cfg.substeps
    sim.after_reset(sim.overflow_seen)  # any int32 (worlds,) flags
    assert sim.thread.calls["after_reset"] == 1
    # The model's state is in the simulator's checkpoint state under its own names.
    arrays = sim.state_arrays()
    assert arrays["engaged"] is sim.thread.engaged and arrays["thread_angle"] is sim.thread.thread_angle
    assert np.all(sim.thread.engaged.numpy() == 1)  # still on the thread: nothing turned it


def test_unknown_and_cuda_only_models_are_refused():
    with pytest.raises(ConfigError, match="not a thread model; allowed: helix, sdf"):
        SimConfig(thread="hydroelastic")
    with pytest.raises(ConfigError, match="needs CUDA"):
        SimConfig(thread="sdf", device="cpu")


def _yaw(pose) -> float:
    return 2.0 * np.arctan2(pose[5], pose[6])  # a rotation about z: xyzw = (0, 0, sin, cos) of half the yaw


def test_place_nut_puts_it_on_the_helix():
    """place_nut(turns): the nut rises half a pitch in half a turn (the thread's lead) and turns by
    half a turn."""
    import newton

    from warp_nutbolt.sim.simulator import Simulator

    sim = Simulator(SimConfig(worlds=1, device="cpu", graph_capture=False))
    start = sim.nut_pose()[0]
    sim.thread.place_nut(0.5)
    newton.eval_fk(sim.model, sim.state_0.joint_q, sim.state_0.joint_qd, sim.state_0)
    placed = sim.nut_pose()[0]
    assert abs(placed[2] - start[2]) == pytest.approx(0.5 * sim.cfg.nut_bolt.pitch, abs=1e-6)
    assert placed[2] - start[2] == pytest.approx(sim.thread.spec.lead * np.pi, abs=1e-6)
    assert np.hypot(*(placed[:2] - start[:2])) < 1e-6  # still on the axis
    assert np.cos(_yaw(placed) - _yaw(start)) == pytest.approx(-1.0, abs=1e-6)
    assert sim.thread_turns()[0] == pytest.approx(0.5, abs=1e-6)
