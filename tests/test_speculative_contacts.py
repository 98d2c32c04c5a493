"""`SimConfig.speculative_contacts`: Newton's normal constraints for contact candidates still apart.

MuJoCo admits only touching contacts, so a finger pad closing on the nut moves unconstrained for
the whole physics step in which it arrives. With speculative contacts its closing speed is bounded
by the gap over the step, so at the paper's 1/120 s the pads stop closer to the nut's flats
(docs/grip.md). The nut's flats lie half the across-flats width (12 mm) from the tool axis; the
finger coordinate is each pad's distance from that axis.
"""

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew
from warp_nutbolt.sim.simulator import Simulator


def _grasp(speculative: bool) -> tuple[dict, float]:
    """One scripted grasp at 1/120 s; returns the demo's result and the smallest finger opening [m]."""
    sim = Simulator(SimConfig(worlds=1, speculative_contacts=speculative, graph_capture=False))
    coord = int(sim.finger_coords()[0, 0])
    openings = []
    physics_step = sim.physics_step

    def recording_step(collide: bool = True) -> None:
        physics_step(collide)
        openings.append(float(sim.state_0.joint_q.numpy()[coord]))

    sim.physics_step = recording_step
    return ScriptedUnscrew(sim, DemoPlan(grasps=1)).run(), min(openings)


def test_speculative_contacts_stop_the_pads_at_the_flats_and_the_nut_still_turns_one_pitch_a_turn():
    half_flats = 0.5 * SimConfig().nut_bolt.nut_across_flats
    with_rows, closest_with = _grasp(True)
    without_rows, closest_without = _grasp(False)
    # Without: the arriving pads sink 1.6 mm into the nut; with: under 1.1 mm.
    assert half_flats - closest_with < 0.0011
    assert half_flats - closest_without > 0.0014
    for result in (with_rows, without_rows):
        assert abs(result["turns"] - 0.5) < 0.01
        assert abs(result["rise_per_turn_mm"] - 2.0) < 0.02
