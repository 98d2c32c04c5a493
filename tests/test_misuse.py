"""Bad input and faults, as a new user meets them: each exits 2 (or 130 for Ctrl-C) with one line
naming the problem, writes nothing, and never runs code a file carries."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from warp_nutbolt.cli.main import main
from warp_nutbolt.hardware.check import COLUMNS
from warp_nutbolt.io.checkpoint import CheckpointError, load_checkpoint, load_resumable, previous_path, save_checkpoint
from warp_nutbolt.io.run_lock import RunLocked, run_lock

TINY = ["--worlds", "2", "--iterations", "1", "--rollout-steps", "2", "--episode-length", "9", "--no-progress"]


def misuse(argv, capsys) -> str:
    """Run the CLI in-process; assert exit 2 without a traceback and return its one stderr line."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


class Payload:
    """Unpickling this creates a marker file: what a hostile checkpoint could do instead."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_checkpoint_carrying_a_pickled_payload_is_refused_unrun(tmp_path, capsys):
    marker = tmp_path / "payload-ran"
    bad = tmp_path / "bad.pt"
    torch.save({"config": {}, "agent": {}, "x": Payload(marker)}, bad)
    line = misuse(["eval", "--checkpoint", str(bad), "--trials", "1", "--out", str(tmp_path / "ev")], capsys)
    assert str(bad) in line and "refused to load" in line
    assert not marker.exists() and not (tmp_path / "ev").exists()


def test_eval_on_the_sdf_thread_without_cuda_is_refused_before_loading(tmp_path, capsys):
    ckpt = tmp_path / "any.pt"
    ckpt.write_bytes(b"not read: the thread is checked first")
    line = misuse(["eval", "--checkpoint", str(ckpt), "--thread", "sdf", "--trials", "1", "--out", str(tmp_path / "ev")], capsys)
    assert "thread='sdf' needs CUDA" in line and "device='cuda'" in line
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize(
    "content, message",
    [(b"\x00not a zip\xff" * 50, "not a readable checkpoint"), (None, "not a warp-nutbolt checkpoint")],
)
def test_damaged_or_foreign_checkpoints_get_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "x.pt"
    if content is None:
        torch.save({"weights": torch.zeros(3)}, path)  # a checkpoint, but not ours
    else:
        path.write_bytes(content)
    line = misuse(["record", "--checkpoint", str(path), "--out", str(tmp_path / "ep.npz")], capsys)
    assert message in line and str(path) in line
    assert not (tmp_path / "ep.npz").exists()


def test_a_checkpoint_of_the_numpy_era_is_named_as_such(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"config": {}, "agent": {}, "env": {"q": np.zeros(3)}}, path)  # as saved before 2026-12-16
    with pytest.raises(CheckpointError, match="before 2026-12-16 .it holds NumPy arrays"):
        load_checkpoint(path)


def test_resume_falls_back_to_the_previous_checkpoint(tmp_path, capsys):
    latest = tmp_path / "latest.pt"
    save_checkpoint(latest, {"config": {}, "agent": {}, "iteration": 1})
    save_checkpoint(latest, {"config": {}, "agent": {}, "iteration": 2})
    assert load_checkpoint(previous_path(latest))["iteration"] == 1 and load_checkpoint(latest)["iteration"] == 2
    latest.write_bytes(latest.read_bytes()[:100])  # cut short after it was written
    with pytest.raises(CheckpointError, match="damaged or truncated"):
        load_checkpoint(latest)
    assert load_resumable(latest)["iteration"] == 1
    assert "resuming from the previous checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize(
    "setting, message",
    [
        ("reward=1", "reward is a group of settings"),
        ('reward.im_near_nut_only="yes"', "reward.im_near_nut_only='yes': expected true or false"),
        ("episode_length=2.5", "episode_length=2.5: expected an integer"),
        ("curriculum.stages=3", "curriculum.stages=3: expected a list of numbers"),
    ],
)
def test_a_mistyped_setting_exits_2_and_writes_nothing(tmp_path, capsys, setting, message):
    out = tmp_path / "run"
    line = misuse(["train", *TINY, "--set", setting, "--out", str(out)], capsys)
    assert message in line
    assert not out.exists()


@pytest.mark.parametrize(
    "source, setting, message",
    [
        (["--checkpoint", "run/checkpoints/latest.pt"], "substeps=6", "eval --set applies to --expert"),
        (["--expert"], "ppo.gamma=0.9", "the scripted expert has no PPO settings"),
        (["--expert"], 'thread="sdf"', "eval has its own flag for it; use --thread"),
        (["--expert"], "episode_length=500", "use --episode-length"),
        (["--expert"], "nonsense=1", "unknown override(s) nonsense"),
    ],
)
def test_eval_settings_outside_the_experts_env_exit_2_and_write_nothing(tmp_path, capsys, source, setting, message):
    out = tmp_path / "eval"
    line = misuse(["eval", *source, "--trials", "1", "--steps", "1", "--set", setting, "--out", str(out)], capsys)
    assert message in line
    assert not out.exists()


def test_a_second_training_on_a_held_directory_exits_2_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "run"
    with run_lock(out):
        line = misuse(["train", *TINY, "--out", str(out)], capsys)
        assert f"PID {os.getpid()}" in line and "in use" in line
        with pytest.raises(RunLocked):
            with run_lock(out):
                pass
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # the refused run wrote nothing


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "run"
    # A process that takes the lock and is killed: the kernel drops its lock with it.
    code = f"from warp_nutbolt.io.run_lock import run_lock\nwith run_lock({str(out)!r}):\n    print('held', flush=True)\n    import time; time.sleep(60)"
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(RunLocked, match=f"PID {holder.pid}"):
        with run_lock(out):
            pass
    holder.kill()
    holder.wait()
    with run_lock(out):
        assert json.loads((out / ".lock").read_text())["pid"] == os.getpid()


def test_a_run_killed_before_its_first_checkpoint_restarts_on_resume(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *TINY, "--out", str(out)]) == 0
    for p in (out / "checkpoints").iterdir():
        p.unlink()  # as if killed during the first iteration
    (out / "metrics.jsonl").write_text('{"iteration": 1, "transit')  # and mid-write
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "no checkpoint yet; restarting its saved config" in captured.err
    records = [json.loads(ln) for ln in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in records] == [1]
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["iteration"] == 1 and summary["transitions"] == 4
    # A torn last line of a run that does have a checkpoint: resume skips it.
    with open(out / "metrics.jsonl", "a") as f:
        f.write('{"iteration": 2, "tra')
    assert main(["train", "--resume", str(out), "--iterations", "2", "--no-progress"]) == 0
    assert [json.loads(ln)["iteration"] for ln in (out / "metrics.jsonl").read_text().splitlines()] == [1, 2]
    # config.json holds the whole resolved env config beside the settings given.
    config = json.loads((out / "config.json").read_text())
    assert config["resolved"]["sim"]["physics_dt"] == pytest.approx(1 / 120) and config["resolved"]["task"]["episode_length"] == 9


def test_resume_without_a_run_exits_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    line = misuse(["train", "--resume", str(tmp_path / "empty")], capsys)
    assert "no config.json there" in line


HOST = {"play-ur": ["--host", "192.0.2.1"]}  # a documentation address: a dry run sends nothing


def write_csv(path, rows):
    path.write_text(",".join(COLUMNS) + "\n" + "".join(",".join(f"{x:.17g}" for x in r) + "\n" for r in rows))


@pytest.mark.parametrize("command", ["check-trajectory", "play-ur", "replay-trajectory"])
@pytest.mark.parametrize("rows", [0, 1])
def test_a_header_only_or_one_row_trajectory_exits_2(tmp_path, capsys, command, rows):
    path = tmp_path / "t.csv"
    write_csv(path, np.zeros((rows, 8)))
    line = misuse([command, str(path), *HOST.get(command, [])], capsys)
    assert f"{rows} rows" in line and "at least 4 rows of 8" in line


def test_export_refuses_limits_above_the_ur5e(tmp_path, capsys):
    episode = tmp_path / "ep.npz"
    episode.write_bytes(b"")  # refused on the flag before the file is read
    line = misuse(["export-trajectory", str(episode), str(tmp_path / "t.csv"), "--velocity", "10"], capsys)
    assert "--velocity 10 exceeds the UR5e's own 3.142" in line
    assert not (tmp_path / "t.csv").exists()


def fast_trajectory(peak_velocity: float, samples: int = 200, rate: float = 480.0) -> np.ndarray:
    """Joint 1 on a smooth cosine bump whose speed peaks at `peak_velocity` [rad/s]."""
    t = np.arange(samples) / rate
    period = t[-1]
    amplitude = peak_velocity * period / (2 * np.pi)
    q1 = amplitude * (1 - np.cos(2 * np.pi * t / period))
    return np.column_stack([t, q1, np.zeros((samples, 5)), np.full(samples, 0.02)])


def test_a_loosened_sidecar_cannot_pass_a_trajectory_over_the_ur5e(tmp_path, capsys):
    from warp_nutbolt.hardware.limits import UR5E, MotionLimits

    path = tmp_path / "t.csv"
    write_csv(path, fast_trajectory(5.0))  # 5 rad/s: over the UR5e's 3.14
    loose = {k: (v if isinstance(v, tuple) else v * 1000) for k, v in MotionLimits().__dict__.items()}
    (tmp_path / "t.json").write_text(json.dumps({"rate_hz": 480.0, "limits": loose}))
    for command in ("check-trajectory", "play-ur", "replay-trajectory"):
        assert main([command, str(path), *HOST.get(command, [])]) == 1
        err = capsys.readouterr().err
        assert "joint 1 velocity" in err and f"exceeds the bound {UR5E.velocity:g}" in err, command


def test_replay_refuses_nan_before_running(tmp_path, capsys):
    data = fast_trajectory(0.5)
    data[50, 3] = np.nan
    path = tmp_path / "t.csv"
    write_csv(path, data)
    assert main(["replay-trajectory", str(path)]) == 1
    captured = capsys.readouterr()
    assert "non-finite value in row 50, column q3" in captured.err and captured.out == ""


def test_ctrl_c_stops_after_the_iteration_with_a_checkpoint(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "warp_nutbolt", "train", "--worlds", "2", "--iterations", "100000", "--rollout-steps", "2", "--episode-length", "9", "--no-progress", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "metrics.jsonl"
    deadline = time.monotonic() + 300
    while not (log.exists() and log.read_text().count("\n") >= 2) and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    # Warp's native library notes a missing CUDA driver on a CPU-only machine, before any of ours.
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith("Warp CUDA warning")]
    assert len(lines) == 1 and "interrupted after iteration" in lines[0] and f"--resume {out}" in lines[0], lines
    iteration = int(lines[0].split("iteration ")[1].split(";")[0])
    assert load_checkpoint(out / "checkpoints" / "latest.pt")["iteration"] == iteration
    assert [json.loads(ln)["iteration"] for ln in log.read_text().splitlines()] == list(range(1, iteration + 1))
    assert stdout == ""


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--dagger-worlds", "4"], "give --dagger ROUNDS too"),
        (["--dagger-keep", "last"], "give --dagger ROUNDS too"),
        (["--dagger-expert", "smooth"], "give --dagger ROUNDS too"),
        (["--dagger-noise", "0.02"], "give --dagger ROUNDS too"),
        (["--fit-steps", "8000"], "give --dagger ROUNDS or --pretrain-expert EPISODES too"),
        (["--init-log-std", "-4.6"], "give --init-from CHECKPOINT too"),
        (["--iterations", "0"], "0 only after DAgger rounds"),
        (["--dagger", "2", "--pretrain-expert", "2"], "DAgger replaces it"),
        (["--dagger", "2", "--learner", "skrl"], "learner='ours'"),
        (["--dagger", "2", "--gpus", "2"], "--dagger runs in one process"),
        (["--stagger-episodes", "--task", "point-mass"], "stagger_episodes needs task='nut'"),
    ],
)
def test_dagger_flags_out_of_place_are_refused(tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    argv = ["train", "--out", str(out), *TINY]
    if "--iterations" in extra:
        i = argv.index("--iterations")
        del argv[i : i + 2]
    line = misuse([*argv, *extra], capsys)
    assert message in line, line
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, message",
    [(["demo", "--worlds", "x"], "'x' is not an integer"), (["nosuch"], "invalid choice: 'nosuch'"), (["train", "--out"], "expected one argument")],
)
def test_argparse_misuse_is_one_line_with_the_reason_first(capsys, argv, message):
    line = misuse(argv, capsys)
    assert message in line and line.startswith("warp-nutbolt") and "--help" in line and "usage:" not in line


def test_an_episode_file_with_pickled_objects_is_refused_without_numpys_unsafe_advice(tmp_path, capsys):
    path = tmp_path / "pickled.npz"
    np.savez(path, metadata_json=np.array([{"format": "warp_nutbolt.episode"}], dtype=object), time=np.zeros(2))
    line = misuse(["export-usd", str(path), str(tmp_path / "out.usda")], capsys)
    assert "pickled Python objects" in line and "unsafe" not in line and "allow_pickle" not in line
    assert not (tmp_path / "out.usda").exists()


def test_building_the_gymnasium_env_prints_nothing_on_stdout(tmp_path):
    """Warp's banner and module-load lines show only with verbose=True (sim/warp_messages.py)."""
    code = (
        "import warp_nutbolt, gymnasium as gym\n"
        "env = gym.make_vec('WarpNutbolt/Unscrew-rt-ir-v0', num_envs=1, device='cpu')\n"
        "env.reset(); env.step(env.action_space.sample())\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ""
    loud = subprocess.run(
        [sys.executable, "-c", code.replace("device='cpu'", "device='cpu', verbose=True")], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert loud.returncode == 0 and "Warp" in loud.stdout  # the banner, when asked for
