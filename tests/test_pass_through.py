"""The pass-through fault: a nut leaving its thread's helix while engaged, against hand-made
trajectories whose departures are known, and on the helix model, which holds the line."""

import numpy as np
import pytest

from warp_nutbolt.evaluation.pass_through import TOLERANCE_PITCHES, helix_departure, pass_through_faults
from warp_nutbolt.evaluation.trials import table_one
from warp_nutbolt.io.episode_file import DISTANCE_NAMES, Episode

PITCH = 0.002


def test_a_nut_on_the_helix_departs_by_nothing_and_one_that_drops_by_the_drop():
    turns = np.linspace(0.0, 5.0, 11)[None].repeat(3, axis=0)
    height = 0.01 + PITCH * turns  # one pitch per turn, up while unscrewed
    height[1, 6:] -= 0.004  # trial 1 drops 4 mm (two pitches) at frame 6, still turning
    height[2, 6:] -= 0.004  # trial 2 drops as much, but after it let go of the thread
    engaged = np.ones_like(turns, bool)
    engaged[2, 6:] = False
    departure = helix_departure(height, turns, engaged, PITCH)
    assert departure == pytest.approx([0.0, 0.004, 0.0], abs=1e-12)
    assert pass_through_faults(departure, PITCH).tolist() == [False, True, False]
    # A left-hand thread rises while turned the other way.
    assert helix_departure(0.01 - PITCH * turns[:1], turns[:1], engaged[:1], PITCH, right_hand=False) == pytest.approx([0.0], abs=1e-12)


def test_each_engaged_stretch_is_measured_from_its_own_start():
    """A nut released, fallen 3 mm and caught again on the thread runs on a new line: no fault."""
    turns = np.array([[0.0, 0.5, 1.0, 1.0, 1.0, 1.5, 2.0]])
    height = np.array([[0.0, 0.001, 0.002, 0.0, -0.001, 0.0, 0.001]])
    engaged = np.array([[True, True, True, False, True, True, True]])
    assert helix_departure(height, turns, engaged, PITCH) == pytest.approx([0.0], abs=1e-12)
    # Half a pitch off is the thread's play, not a fault; one pitch is.
    assert pass_through_faults(np.array([0.5, TOLERANCE_PITCHES]) * PITCH, PITCH).tolist() == [False, True]


def test_table_one_counts_pass_through_before_separation_only():
    frames = 6
    turns = np.tile(np.arange(frames, dtype=float), (2, 1))
    body_q = np.zeros((2, frames, 1, 7))
    body_q[..., 6] = 1.0
    body_q[:, :, 0, 2] = PITCH * turns
    body_q[0, 3:, 0, 2] -= 0.005  # trial 0: 5 mm down through the thread before separating
    body_q[1, 5, 0, 2] += 0.02  # trial 1: lifted 20 mm after it separated at frame 4
    d = np.zeros((2, frames, 4))
    d[1, 4:, 3] = 1.0
    meta = {"distance_names": list(DISTANCE_NAMES), "policy_dt": 0.05, "nut_body": 0, "target": [0.0, 0.0, 1.0],
            "sim_config": {"nut_bolt": {"pitch": PITCH, "right_hand": True}}}  # fmt: skip
    ep = Episode(metadata=meta, arrays={"distances": d, "body_q": body_q, "nut_turns": turns, "on_thread": np.ones((2, frames), np.int8), "time": np.arange(frames) * 0.05})
    t = table_one(ep)
    assert t["pass_through_faults"] == 1
    assert [x["pass_through"] for x in t["per_trial"]] == [True, False]
    assert t["per_trial"][0]["helix_departure_m"] == pytest.approx(0.005)


def test_the_helix_model_passes_no_nut_through_its_thread(tmp_path):
    """The scripted expert's episodes on the helix thread (CPU) keep to the helix to float
    rounding: zero faults, and a departure far below a pitch."""
    from warp_nutbolt.cli.main import main

    assert main(["eval", "--expert", "--trials", "2", "--seed", "3", "--episode-length", "120", "--out", str(tmp_path / "ev")]) == 0
    import json

    result = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert result["pass_through_faults"] == 0
    assert max(x["helix_departure_m"] for x in result["per_trial"]) < 1e-6
    assert "| Nuts through the thread (pass-through faults) | 0 of 2 |" in (tmp_path / "ev" / "table.md").read_text()
