"""Table I metrics on hand-made trajectories with known values; eval is deterministic end to end."""

import json

import numpy as np
import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.evaluation.trials import table_one, wilson_interval
from warp_nutbolt.io.episode_file import DISTANCE_NAMES, Episode, read_episode

TARGET = np.array([0.45, 0.1, 0.0545])


def hand_made() -> Episode:
    frames = 5
    d = np.zeros((2, frames, 4))
    # Trial 0 separates at frame 3 and reaches C at frame 4.
    d[0, :, 0] = [0.01, 0.02, 0.03, 0.004, 0.006]
    d[0, :, 1] = [0.004, 0.005, 0.006, 0.002, 0.004]
    d[0, :, 2] = [0.03, 0.02, 0.015, 0.01, 0.0]
    d[0, :, 3] = [0, 0, 0, 1, 1]
    # Trial 1 never separates.
    d[1, :, 0] = 0.01
    d[1, :, 1] = 0.002
    d[1, :, 2] = 0.03
    body_q = np.zeros((2, frames, 1, 7))
    body_q[..., 6] = 1.0
    body_q[:, :, 0, :3] = TARGET - [0.0, 0.0, 0.03]
    body_q[0, 4, 0, :3] = TARGET + [0.001, 0.001, 0.0005]  # within 2.5 mm xy and 0.75 mm z: success
    body_q[0, 3, 0, :3] = TARGET + [0.0, 0.0, -0.001]  # 1 mm below in z: not yet
    meta = {"distance_names": list(DISTANCE_NAMES), "policy_dt": 0.05, "nut_body": 0, "target": TARGET.tolist()}
    return Episode(metadata=meta, arrays={"distances": d, "body_q": body_q, "time": np.arange(frames) * 0.05})


def test_table_one_by_hand():
    t = table_one(hand_made())
    assert (t["trials"], t["successes"], t["success_rate"]) == (2, 1, 0.5)
    assert [x["success"] for x in t["per_trial"]] == [True, False]
    assert t["separation_time_s"] == pytest.approx(0.15) and t["separated_trials"] == 1
    pre = t["pre_separation"]
    # Per-trial means over pre-separation frames: xy 0.02 and 0.01, z 0.005 and 0.002.
    assert pre["fingertip_nut_xy"] == pytest.approx({"mean": 0.015, "max": 0.02, "min": 0.01})
    assert pre["fingertip_nut_z"] == pytest.approx({"mean": 0.0035, "max": 0.005, "min": 0.002})
    post = t["post_separation"]  # trial 0 only, frames 3 and 4
    assert post["nut_target"] == pytest.approx({"mean": 0.005, "max": 0.005, "min": 0.005})
    assert post["fingertip_nut_xy"]["mean"] == pytest.approx(0.005)
    assert post["fingertip_nut_z"]["mean"] == pytest.approx(0.003)
    # Nut rise, last frame minus first: trial 0 from 30 mm below C to 0.5 mm above, trial 1 none.
    assert [x["nut_rise_m"] for x in t["per_trial"]] == pytest.approx([0.0305, 0.0])
    assert t["nut_rise_m"] == pytest.approx({"mean": 0.01525, "max": 0.0305, "min": 0.0})


def test_wilson_interval_known_values():
    assert wilson_interval(1, 2) == pytest.approx((0.0945, 0.9055), abs=1e-4)
    assert wilson_interval(9, 10) == pytest.approx((0.5958, 0.9821), abs=1e-4)
    assert wilson_interval(0, 10)[0] == pytest.approx(0.0, abs=1e-12) and wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_eval_is_deterministic_and_tables(tmp_path, capsys):
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.config import PPOConfig
    from warp_nutbolt.learners.training import make_trainer

    cfg = TrainConfig(variant="rt-ir", worlds=2, iterations=1, env_overrides={"episode_length": 8}, ppo=PPOConfig(rollout_steps=4, actor_hidden=(16,), critic_hidden=(16,)))
    make_trainer(cfg, tmp_path / "run").run(progress=False)
    ckpt = str(tmp_path / "run" / "checkpoints" / "latest.pt")
    for name in ("a", "b"):
        assert main(["eval", "--checkpoint", ckpt, "--trials", "3", "--seed", "7", "--out", str(tmp_path / name)]) == 0
    a, b = (tmp_path / "a" / "eval.json").read_bytes(), (tmp_path / "b" / "eval.json").read_bytes()
    assert a == b
    result = json.loads(a)
    assert result["trials"] == 3 and len(result["per_trial"]) == 3 and result["variant"] == "rt-ir" and result["thread"] == "helix"
    for f in ("table.md", "distances.png", "per_step.csv", "episodes.npz"):
        assert (tmp_path / "a" / f).stat().st_size > 0, f
    assert len((tmp_path / "a" / "per_step.csv").read_text().splitlines()) == 1 + 3 * 9
    assert main(["table", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "t.md")]) == 0
    text = (tmp_path / "t.md").read_text()
    assert "paper rt-ir" in text and "90%" in text and "21.67" in text and "Nut-target distance" in text
    assert text.count("paper rt-ir") == 1  # two evaluations of one variant share the paper's column
    assert "| Nut rise, first to last frame (m) | " in text
    # Trial 2 of seed 7 replays alone as seed 9, bit for bit: env and policy are batch-invariant.
    assert main(["eval", "--checkpoint", ckpt, "--trials", "1", "--seed", "9", "--out", str(tmp_path / "alone")]) == 0
    batch, alone = read_episode(tmp_path / "a" / "episodes.npz"), read_episode(tmp_path / "alone" / "episodes.npz")
    for key in ("body_q", "actions", "distances"):
        assert np.array_equal(batch[key][2], alone[key][0]), key
    capsys.readouterr()
    # At a time limit the policy never saw (trained at 8 steps, evaluated at 5).
    assert main(["eval", "--checkpoint", ckpt, "--trials", "2", "--episode-length", "5", "--out", str(tmp_path / "c")]) == 0
    short = json.loads((tmp_path / "c" / "eval.json").read_text())
    assert short["episode_length"] == 5 and short["time_limit_s"] == pytest.approx(0.25)
    assert len((tmp_path / "c" / "per_step.csv").read_text().splitlines()) == 1 + 2 * 6
    # Progress on stderr: about ten lines, here every step of five (ceil(5 / 10) = 1).
    steps = [line.split(",")[0] for line in capsys.readouterr().err.splitlines() if line.startswith("warp-nutbolt: eval step")]
    assert steps == [f"warp-nutbolt: eval step {k}/5" for k in range(1, 6)]
    with pytest.raises(SystemExit) as info:
        main(["table", str(tmp_path), "--out", str(tmp_path / "x.md")])
    assert info.value.code == 2


def test_policy_trained_on_a_range_of_limits_is_evaluated_at_one(tmp_path):
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.config import PPOConfig
    from warp_nutbolt.learners.training import make_trainer

    env = {"episode_length": 8, "episode_length_range": (4, 8)}
    cfg = TrainConfig(variant="rt-ir", worlds=2, iterations=1, env_overrides=env, ppo=PPOConfig(rollout_steps=4, actor_hidden=(16,), critic_hidden=(16,)))
    make_trainer(cfg, tmp_path / "run").run(progress=False)
    assert main(["eval", "--checkpoint", str(tmp_path / "run" / "checkpoints" / "latest.pt"), "--trials", "3", "--out", str(tmp_path / "e")]) == 0
    result = json.loads((tmp_path / "e" / "eval.json").read_text())
    assert result["episode_length"] == 8 and result["time_limit_s"] == pytest.approx(0.4)
    ep = read_episode(tmp_path / "e" / "episodes.npz")
    assert ep.metadata["task_config"]["episode_length_range"] is None and ep.frames == 9


def test_table_columns_of_same_named_directories_differ():
    from pathlib import Path

    from warp_nutbolt.evaluation.report import distinct_names

    assert distinct_names([Path("runs/a/eval"), Path("runs/b/eval"), Path("runs/ppo")]) == ["a/eval", "b/eval", "ppo"]
    assert distinct_names([Path("x/y/eval"), Path("z/y/eval")]) == ["x/y/eval", "z/y/eval"]
