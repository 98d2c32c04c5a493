"""The scripted demo unscrews through finger contact alone: one pitch of rise per measured turn."""

import numpy as np

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew, min_jerk
from warp_nutbolt.sim.simulator import Simulator


def test_min_jerk_profile():
    t = np.linspace(0, 1, 11)
    s = min_jerk(t)
    assert s[0] == 0 and s[-1] == 1 and np.isclose(s[5], 0.5)
    assert np.all(np.diff(s) >= 0)


def test_demo_regrasps_and_unscrews_more_than_a_turn():
    sim = Simulator(SimConfig(worlds=2))
    result = ScriptedUnscrew(sim, DemoPlan(grasps=3)).run()
    # Three half-turn grasps; the pads may slip a little, never gain.
    assert 1.0 < result["turns"] <= 1.5 + 1e-3
    assert abs(result["rise_per_turn_mm"] - 2.0) < 0.04
    assert np.all(sim.thread.engaged.numpy() == 1)  # 3 mm up a 19 mm run: still on the thread
