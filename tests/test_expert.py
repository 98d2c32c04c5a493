"""The scripted expert unscrews the nut within the paper's 35 s through the policy's actions,
and `eval --expert` reports it as it reports a checkpoint."""

import json

import numpy as np

from warp_nutbolt.cli.main import main
from warp_nutbolt.io.episode_file import read_episode


def test_eval_expert_succeeds_in_time(tmp_path, capsys):
    out = tmp_path / "expert"
    assert main(["eval", "--expert", "--trials", "2", "--seed", "0", "--device", "cpu", "--out", str(out)]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert last["success_rate"] == 1.0 and 0.0 < last["separation_time_s"] < 35.0
    result = json.loads((out / "eval.json").read_text())
    assert result["controller"] == "expert" and result["trials"] == 2
    assert result["success_tolerance_m"] == {"z": 0.00075, "xy": 0.0025}
    for trial in result["per_trial"]:
        # From 9.25-9.75 turns below separation to 13 mm above it: the nut rises one pitch (2 mm)
        # per turn while threaded, so its net turns are at least its rise on the thread / pitch.
        assert trial["success"] and trial["separated"]
        assert trial["nut_turns"] >= 9.0
        assert trial["nut_rise_m"] > 0.0185 + 0.013 - 0.001
        assert trial["lifted"] == 1.0 and 0.0 < trial["fraction_grasped"] < 1.0
    assert (out / "table.md").is_file() and (out / "distances.png").is_file()
    # The file's arm targets are the commands the joints followed, frame by frame: on the CPU a
    # kept view of the live command buffer once left every frame holding the last command.
    ep = read_episode(out / "episodes.npz")
    # Joints 1-4 move with the orbit (the last command is 0.02-0.04 rad from the path, on average).
    lag = np.abs(ep["joint_q"][:, :, :4] - ep["targets"][:, :, :4]).mean(axis=(0, 1))
    path = np.abs(np.diff(ep["targets"][:, :, :4], axis=1)).sum(axis=1).min()
    assert np.all(lag < 0.005) and path > 0.5, (lag, path)


def test_eval_expert_set_plays_in_the_env_it_names(tmp_path, capsys):
    """`eval --expert --set` is how the expert is judged at a policy's physics (the sdf
    transfer asks whether the expert holds the nut at 1/480 s): the episode's own record of the
    scene, not the flag, shows the step it ran at."""
    out = tmp_path / "expert-fine"
    argv = ["eval", "--expert", "--trials", "1", "--steps", "2", "--set", "physics_dt=0.004166666666666667", "--set", "substeps=12", "--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    result = json.loads((out / "eval.json").read_text())
    assert result["env_settings"] == {"physics_dt": 0.004166666666666667, "substeps": 12}
    sim = read_episode(out / "episodes.npz").metadata["sim_config"]
    assert (sim["physics_dt"], sim["substeps"]) == (1 / 240, 12)
    assert sim["physics_dt"] * sim["substeps"] == 0.05  # still the paper's 20 Hz policy step


def test_success_tolerances_come_from_the_run(tmp_path):
    """A run with tighter tolerances is judged by them: here none succeeds at 1 micrometre."""
    from warp_nutbolt.evaluation.recorder import record_expert
    from warp_nutbolt.evaluation.trials import table_one

    path = record_expert(tmp_path / "ep.npz", trials=1, seed=3, reward={"success_z": 1e-6, "success_xy": 1e-6})
    ep = read_episode(path)
    result = table_one(ep)
    assert result["success_tolerance_m"] == {"z": 1e-6, "xy": 1e-6}
    assert result["successes"] == 0 and result["separated_trials"] == 1
    # The env's own success flag agrees with the file's judgement at every step.
    success = ep["metrics"][0, :, ep.metadata["metric_names"].index("success")]
    assert not np.any(success)
