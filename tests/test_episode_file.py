"""Episode files: round trip, the scripted recording's content, and clean rejection of bad files."""

import json
import zipfile

import numpy as np
import pytest
import torch

from warp_nutbolt.cli.main import main
from warp_nutbolt.evaluation.distances import table_distances
from warp_nutbolt.io.episode_file import EpisodeFileError, read_episode, write_episode


def small_arrays(k=2, f=4, bodies=3):
    rng = np.random.default_rng(0)
    return {
        "time": np.arange(f + 1) * 0.05,
        "body_q": rng.normal(size=(k, f + 1, bodies, 7)).astype(np.float32),
        "joint_q": rng.normal(size=(k, f + 1, 8)).astype(np.float32),
        "targets": rng.normal(size=(k, f + 1, 7)).astype(np.float32),
        "nut_turns": rng.normal(size=(k, f + 1)),
        "distances": rng.normal(size=(k, f + 1, 4)).astype(np.float32),
        "actions": rng.normal(size=(k, f, 7)).astype(np.float32),
    }


def test_round_trip(tmp_path):
    arrays = small_arrays()
    path = write_episode(tmp_path / "e.npz", {"controller": "test", "seed": 3}, arrays)
    ep = read_episode(path)
    assert ep.metadata["version"] == 1 and ep.metadata["seed"] == 3
    assert (ep.trials, ep.frames) == (2, 5)
    for name, a in arrays.items():
        np.testing.assert_array_equal(ep[name], a)
    assert not list(tmp_path.glob("*.tmp"))


def test_bad_files_are_rejected_cleanly(tmp_path):
    path = write_episode(tmp_path / "e.npz", {}, small_arrays())
    data = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(EpisodeFileError, match="damaged"):
        read_episode(cut)
    with pytest.raises(EpisodeFileError, match="no such episode file"):
        read_episode(tmp_path / "missing.npz")
    # A newer version than this code knows.
    future = tmp_path / "future.npz"
    with np.load(path) as z:
        content = {k: z[k] for k in z.files}
    meta = json.loads(content["metadata_json"].tobytes())
    meta["version"] = 99
    content["metadata_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(future, **content)
    with pytest.raises(EpisodeFileError, match="version 99; this warp_nutbolt reads version 1"):
        read_episode(future)
    with pytest.raises(EpisodeFileError, match="shape"):
        bad = small_arrays()
        bad["joint_q"] = bad["joint_q"][:, :-1]
        write_episode(tmp_path / "bad.npz", {}, bad)
    assert zipfile.is_zipfile(path)


def test_table_distances_by_hand():
    nut = np.array([[[0.0, 0.0, 0.02], [0.0, 0.0, 0.045], [0.0, 0.0, 0.005]]])
    tcp = nut + np.array([[[0.003, 0.004, 0.01], [0.0, 0.0, -0.002], [0.0, 0.0, 0.1]]])
    d = table_distances(nut, tcp, target=np.array([0.0, 0.0, 0.05]), band=0.013)
    np.testing.assert_allclose(d[0, :, 0], [0.005, 0.0, 0.0], atol=1e-12)  # 3-4-5
    np.testing.assert_allclose(d[0, :, 1], [0.01, 0.002, 0.1], atol=1e-12)
    np.testing.assert_allclose(d[0, :, 2], [0.03, 0.005, 0.045], atol=1e-12)
    assert d[0, :, 3].tolist() == [0.0, 1.0, 1.0]  # separated latches: the drop keeps it


def test_record_scripted_episode(tmp_path, capsys):
    out = tmp_path / "demo.npz"
    assert main(["record", "--scripted", "--grasps", "1", "--out", str(out)]) == 0
    ep = read_episode(out)
    assert ep.metadata["controller"] == "scripted" and ep.metadata["body_labels"][-1] == "nut"
    nut = ep.metadata["nut_body"]
    turns = ep["nut_turns"][0, -1]
    rise = ep["body_q"][0, -1, nut, 2] - ep["body_q"][0, 0, nut, 2]
    assert turns == pytest.approx(0.5, abs=0.01)
    assert rise == pytest.approx(0.002 * turns, rel=0.02)  # one pitch per turn
    # The recorded finger targets follow the plan: open, closed on the nut, open.
    assert ep["targets"][0, :, 6].max() == pytest.approx(0.02) and ep["targets"][0, :, 6].min() == 0.0


def test_record_policy_episode(tmp_path):
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.config import PPOConfig
    from warp_nutbolt.learners.training import make_trainer

    cfg = TrainConfig(variant="rt-ir", worlds=2, iterations=1, env_overrides={"episode_length": 6}, ppo=PPOConfig(rollout_steps=3, actor_hidden=(16,), critic_hidden=(16,)))
    make_trainer(cfg, tmp_path / "run").run(progress=False)
    out = tmp_path / "policy.npz"
    assert main(["record", "--checkpoint", str(tmp_path / "run/checkpoints/latest.pt"), "--trials", "2", "--out", str(out)]) == 0
    ep = read_episode(out)
    assert ep["actions"].shape == (2, 6, 7) and ep["reward_terms"].shape == (2, 6, len(ep.metadata["term_names"])) == (2, 6, 9)
    assert ep["metrics"].shape == (2, 6, len(ep.metadata["metric_names"]))
    assert ep["body_q"].shape[1] == 7  # start + 6 steps, no reset at the limit
    assert np.all(np.abs(ep["actions"]) <= 1.0) and torch.isfinite(torch.from_numpy(ep["body_q"])).all()
    with pytest.raises(SystemExit) as info:
        main(["record", "--checkpoint", str(tmp_path / "nope.pt"), "--out", str(out)])
    assert info.value.code == 2
