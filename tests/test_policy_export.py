"""`export-policy`: the actor's mean action, observation normalisation included, as ONNX and
TorchScript that reproduce torch's action on observations from real episodes."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from warp_nutbolt.cli.main import main
from warp_nutbolt.evaluation.recorder import policy_env
from warp_nutbolt.io.checkpoint import load_checkpoint
from warp_nutbolt.kernels.observations import OBS_FIELDS, TIME_FIELD

RELEASED = Path(__file__).parents[1] / "docs/results/policies/table1-cpu-rt-ir.pt"
"""Table I's rt-ir policy on the CPU (it observes the remaining time)."""


@pytest.fixture(scope="module")
def episode_observations() -> tuple[np.ndarray, np.ndarray]:
    """1,000 observations of the policy's own episodes (10 trials x 100 steps) and its actions there."""
    state = load_checkpoint(RELEASED)
    env, act, _ = policy_env(RELEASED, state, trials=10, seed=0)
    obs, seen, actions = env.reset(), [], []
    for _ in range(100):
        action = act(obs)
        seen.append(obs.clone())
        actions.append(action.clone())
        obs, *_ = env.step(action)
    return torch.cat(seen).numpy(), torch.cat(actions).numpy()


def test_onnx_and_torchscript_give_torchs_action(tmp_path, episode_observations, capsys):
    import onnxruntime

    obs, torch_action = episode_observations
    assert obs.shape == (1000, 43) and np.ptp(obs[:, 2]) > 0  # the nut moved: real episode states
    for fmt, name in (("onnx", "policy.onnx"), ("torchscript", "policy.pt")):
        out = tmp_path / name
        assert main(["export-policy", str(RELEASED), "--format", fmt, "--out", str(out)]) == 0
        printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert printed["written_to"] == str(out) and Path(printed["spec"]).is_file()
        if fmt == "onnx":
            runtime = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
            action = runtime.run(["action"], {"observation": obs})[0]
        else:
            action = torch.jit.load(str(out))(torch.from_numpy(obs)).detach().numpy()
        assert action.shape == (1000, 7)
        assert np.abs(action - torch_action).max() < 1e-5


def test_the_spec_names_every_observation_column_and_the_rate(tmp_path):
    out = tmp_path / "policy.onnx"
    assert main(["export-policy", str(RELEASED), "--format", "onnx", "--out", str(out)]) == 0
    spec = json.loads((tmp_path / "policy.onnx.json").read_text())
    fields = [f["name"] for f in spec["observation"]]
    assert fields == [name for name, _ in OBS_FIELDS + (TIME_FIELD,)] and spec["time_input"]
    columns = [c for f in spec["observation"] for c in range(*f["columns"])]
    assert columns == list(range(43)) and spec["input"]["shape"] == ["batch", 43]
    assert spec["policy_rate_hz"] == pytest.approx(20.0) and spec["time_limit_s"] == pytest.approx(35.0)
    assert [a["name"] for a in spec["action"]] == ["tcp_x", "tcp_y", "tcp_z", "tcp_rx", "tcp_ry", "tcp_rz", "grip"]
    assert spec["robot_limits"]["joint_velocity_limit_rad_s"] == pytest.approx(np.pi)
    assert len(spec["checkpoint_sha256"]) == 64


def test_a_missing_or_foreign_checkpoint_exits_2(tmp_path, capsys):
    for path, says in ((tmp_path / "none.pt", "no such checkpoint"), (tmp_path / "foreign.pt", "not a warp-nutbolt checkpoint")):
        if path.name == "foreign.pt":
            torch.save({"weights": torch.zeros(3)}, path)
        with pytest.raises(SystemExit) as info:
            main(["export-policy", str(path), "--format", "onnx", "--out", str(tmp_path / "p.onnx")])
        err = capsys.readouterr().err
        assert info.value.code == 2 and says in err and "Traceback" not in err
        assert not (tmp_path / "p.onnx").exists()
