"""Hardware trajectories: clipping, ruckig up-sampling within bounds, the checker, play-ur, replay."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.hardware.check import COLUMNS, check_trajectory, read_trajectory_csv
from warp_nutbolt.hardware.export import clip_targets, upsample
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.hardware.play_ur import APPROACH_SPEED, play_ur
from warp_nutbolt.io.episode_file import read_episode, write_episode

# Fast enough for the scripted demo (its wrist peaks at 2.45 rad/s), still under the UR5e's 3.14.
DEMO_LIMITS = ["--velocity", "2.8", "--clip-per-step", "0.14", "--acceleration", "8", "--jerk", "80"]


@pytest.fixture(scope="module")
def demo_episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("ep") / "demo.npz"
    assert main(["record", "--scripted", "--grasps", "1", "--out", str(path)]) == 0
    return path


def test_large_jump_is_clipped_and_reported():
    targets = np.zeros((5, 6))
    targets[2:, 1] = 0.3  # a 0.3 rad jump of joint 2 at step 2
    out, stats = clip_targets(targets, 0.05)
    np.testing.assert_allclose(out[:, 1], [0.0, 0.0, 0.05, 0.10, 0.15])
    assert stats["clipped_steps_per_joint"] == [0, 3, 0, 0, 0, 0]
    assert stats["max_excess_rad_per_joint"][1] == pytest.approx(0.25)


def test_steps_at_the_limit_in_float32_are_not_counted_as_clipped():
    # A policy trained at the export's bound commands steps of exactly 0.05 rad; stored as float32
    # near 1 rad they come out up to a few 1e-7 rad over it.
    targets = (1.0 + 0.05 * np.arange(6, dtype=np.float64)[:, None] * np.ones((1, 6))).astype(np.float32)
    assert np.abs(np.diff(targets.astype(np.float64), axis=0)).max() > 0.05
    out, stats = clip_targets(targets.astype(np.float64), 0.05)
    assert stats["clipped_steps"] == 0
    assert np.abs(np.diff(out, axis=0)).max() <= 0.05 + 1e-12  # still cut to the limit
    targets[5, 0] += 1e-5  # a step really over the limit is counted
    assert clip_targets(targets.astype(np.float64), 0.05)[1]["clipped_steps_per_joint"][0] == 1


def test_upsampled_trajectory_meets_every_bound():
    lim = MotionLimits()
    rng = np.random.default_rng(1)
    arm = np.cumsum(rng.uniform(-0.05, 0.05, size=(40, 6)), axis=0)
    grip = np.clip(0.02 + np.cumsum(rng.uniform(-0.004, 0.004, size=(40, 1)), axis=0), 0.0, 0.05)
    samples = upsample(np.concatenate([arm, grip], axis=1), 0.05, 480.0, lim)
    result = check_trajectory(samples, 480.0, lim)
    assert result.ok, result.violations
    dt = 1 / 480
    assert np.allclose(np.diff(samples[:, 0]), dt)
    for order, bound in ((1, lim.velocity), (2, lim.acceleration), (3, lim.jerk)):
        assert np.abs(np.diff(samples[:, 1:7], n=order, axis=0) / dt**order).max() <= bound * (1 + 1e-6)
    np.testing.assert_allclose(samples[-1, 1:], np.concatenate([arm[-1], grip[-1]]), atol=1e-6)  # ends at the last target


def test_gripper_column_keeps_to_its_range_and_speed():
    # The expert's gripper closing onto its end stop while the arm moves: retargeted every 50 ms
    # while still closing, its plan ran past the stop, to -4.9 mm here; it now stops at 0.
    waypoints = np.loadtxt(Path(__file__).parent / "data" / "expert_waypoints_gripper_closing.csv", delimiter=",", skiprows=3)
    lim = MotionLimits()
    samples = upsample(waypoints, 0.05, 480.0, lim)
    assert check_trajectory(samples, 480.0, lim).ok
    g = samples[:, 7]
    assert 0.0 <= g.min() < 1e-9 and g.max() == pytest.approx(waypoints[:, 6].max()) and g[-1] == pytest.approx(waypoints[-1, 6])
    assert np.abs(np.diff(g)).max() <= lim.gripper_velocity / 480.0 * (1 + 1e-9)


def test_a_turn_from_rest_follows_the_20_hz_path_without_a_run_up():
    # The wrist at rest, then turned at 0.7 rad/s (0.035 rad a step, under the 0.05 clip) for 40
    # steps, then held: the scripted expert's regrasp swing. Passing each waypoint at the next
    # segment's speed, from rest 0.035 rad away, needs more room than 4 rad/s^2 gives: the former
    # plan backed the wrist 0.06 rad the wrong way first, ran 0.31 rad behind, and overshot the end.
    lim = MotionLimits()
    waypoints = np.zeros((60, 7))
    waypoints[:, 6] = 0.02  # gripper held
    waypoints[:, 5] = -0.035 * np.clip(np.arange(60) - 5, 0, 40)

    def path(samples):  # the 20 Hz commands, linear between waypoints, at the samples' times
        return np.interp(samples[:, 0], 0.05 * np.arange(60), waypoints[:, 5])

    samples = upsample(waypoints, 0.05, 480.0, lim)
    assert check_trajectory(samples, 480.0, lim).ok
    wrist = samples[:, 6]
    assert wrist.max() <= 1e-12 and wrist.min() >= waypoints[-1, 5] - 1e-12  # never the wrong way, no overshoot
    assert np.abs(wrist - path(samples)).max() < 0.035  # within one step's turn of the 20 Hz path
    former = upsample(waypoints, 0.05, 480.0, lim, lookahead=0)
    assert former[:, 6].max() > 0.05 and np.abs(former[:, 6] - path(former)).max() > 0.3


def test_a_target_ruckig_throws_on_is_aimed_at_one_waypoint_nearer():
    # A policy trial at 1 rad/s, 10 rad/s^2, 200 rad/s^3, aiming one waypoint ahead: ruckig 0.19.4
    # threw ("error in step 1") from a state within the bounds towards a reachable waypoint, and
    # the export stopped with a traceback.
    waypoints = np.loadtxt(Path(__file__).parent / "data" / "policy_waypoints_ruckig_edge.csv", delimiter=",", skiprows=3)
    lim = dataclasses.replace(MotionLimits(), acceleration=10.0, jerk=200.0)
    samples = upsample(waypoints, 0.05, 480.0, lim, lookahead=1)
    assert check_trajectory(samples, 480.0, lim).ok
    np.testing.assert_allclose(samples[-1, 1:], waypoints[-1], atol=1e-6)  # settles on the last waypoint


def test_a_trajectory_ruckig_cannot_plan_is_refused_with_the_fix(monkeypatch):
    import ruckig

    from warp_nutbolt.hardware.export import TrajectoryError

    class Throwing(ruckig.Ruckig):
        def update(self, inp, out):
            raise ruckig.RuckigError("[ruckig] error in step 1, dof: 5 input:")

    monkeypatch.setattr(ruckig, "Ruckig", Throwing)
    waypoints = np.zeros((5, 7))
    with pytest.raises(TrajectoryError, match=r"waypoint 1 at t = 0.0000 s, aiming 3 to 0 waypoints ahead \(\[ruckig\] error in step 1.*try other --lookahead or motion limits"):
        upsample(waypoints, 0.05, 480.0, MotionLimits())


def write_csv(path, data):
    path.write_text(",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{x:.9f}" for x in r) for r in data) + "\n")


def test_bad_files_are_rejected_with_the_right_message(tmp_path, capsys):
    t = np.arange(50) / 480
    good = np.column_stack([t, np.zeros((50, 6)), np.full(50, 0.02)])
    cases = {
        "jump": (lambda d: d.__setitem__((25, 3), 0.2), "joint 3 velocity 96.0000 at row 24 exceeds the bound 1"),
        "range": (lambda d: d.__setitem__((slice(None), 3), 3.5), "joint 3 leaves its range"),
        "time": (lambda d: d.__setitem__((10, 0), d[10, 0] + 0.001), "time is not monotonic at 480 Hz: row 10"),
        "nan": (lambda d: d.__setitem__((7, 2), np.nan), "non-finite value in row 7, column q2"),
    }
    for name, (damage, message) in cases.items():
        data = good.copy()
        damage(data)
        path = tmp_path / f"{name}.csv"
        write_csv(path, data)
        (tmp_path / f"{name}.json").write_text(json.dumps({"rate_hz": 480.0}))
        assert main(["check-trajectory", str(path)]) == 1, name
        assert message in capsys.readouterr().err, name
    write_csv(tmp_path / "good.csv", good)
    assert main(["check-trajectory", str(tmp_path / "good.csv")]) == 0
    (tmp_path / "header.csv").write_text("t,a,b\n0,1,2\n")
    with pytest.raises(SystemExit) as info:
        main(["check-trajectory", str(tmp_path / "header.csv")])
    assert info.value.code == 2
    assert "header" in capsys.readouterr().err


def test_export_check_and_replay_the_scripted_demo(demo_episode, tmp_path, capsys):
    out = tmp_path / "demo.csv"
    assert main(["export-trajectory", str(demo_episode), str(out), "--rate", "480", *DEMO_LIMITS]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["check"]["ok"] and side["rate_hz"] == 480.0 and side["clipping"]["clipped_steps"] == 0
    data = read_trajectory_csv(out)
    assert len(data) == side["samples"] and np.all(np.abs(data[:, 1:7]) <= 2 * np.pi)
    assert main(["check-trajectory", str(out)]) == 0
    capsys.readouterr()
    # Open loop in simulation: the PD drives track the file within 0.01 rad (gravity sag of the
    # shoulder included), and the nut comes off the same half turn as in the recorded episode.
    assert main(["replay-trajectory", str(out)]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert max(report["tracking_error_max_rad"]) < 0.01
    assert report["nut_turns"] == pytest.approx(report["episode_nut_turns"], abs=0.02)
    assert report["nut_rise_mm"] == pytest.approx(2.0 * report["nut_turns"], rel=0.02)
    # It replays in the episode's own simulation and judges the nut by the episode's target.
    assert report["physics_dt_s"] == pytest.approx(side["sim_config"]["physics_dt"])
    assert len(side["target"]) == 3 and side["separation_band"] > 0
    # Replayed together, one world each, every file gives its own replay's report: here the same
    # file beside a copy whose wrist is held 0.2 s longer at the start (it ends later).
    late = tmp_path / "late.csv"
    hold = np.repeat(data[:1], 96, axis=0)
    shifted = np.concatenate([hold, data], axis=0)
    shifted[:, 0] = np.arange(len(shifted)) / side["rate_hz"]
    late.write_text(",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{x:.17g}" for x in row) for row in shifted) + "\n")
    late.with_suffix(".json").write_text(json.dumps(side))
    assert main(["replay-trajectory", str(out), str(late)]) == 0
    both = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert both["files"] == 2 and both["nut_separated"] == 2 * report["nut_separated"]
    alone, shifted_report = both["per_file"]
    assert alone["nut_turns"] == pytest.approx(report["nut_turns"], abs=1e-6)
    assert alone["physics_steps"] == report["physics_steps"]
    assert shifted_report["duration_s"] == pytest.approx(report["duration_s"] + 0.2, abs=report["physics_dt_s"])
    assert shifted_report["nut_turns"] == pytest.approx(report["nut_turns"], abs=0.02)


def test_replay_refuses_files_from_different_simulations(demo_episode, tmp_path, capsys):
    out = tmp_path / "demo.csv"
    assert main(["export-trajectory", str(demo_episode), str(out), *DEMO_LIMITS]) == 0
    other = tmp_path / "other.csv"
    other.write_text(out.read_text())
    side = json.loads(out.with_suffix(".json").read_text())
    side["sim_config"]["physics_dt"] = 1.0 / 480.0
    other.with_suffix(".json").write_text(json.dumps(side))
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(["replay-trajectory", str(out), str(other)])
    assert info.value.code == 2
    assert "was recorded in another simulation" in capsys.readouterr().err


def test_replay_rebuilds_the_episodes_physics_step():
    """A policy trained at 1/480 s is replayed at 1/480 s, not at the default 1/120 s."""
    from warp_nutbolt.config.sim import SimConfig
    from warp_nutbolt.hardware.sidecar import episode_sim_config

    recorded = dataclasses.asdict(SimConfig(physics_dt=1.0 / 480.0, substeps=24, worlds=16, device="cuda"))
    cfg = episode_sim_config({"sim_config": recorded}, "cpu", "helix")
    assert cfg.physics_dt == 1.0 / 480.0 and cfg.substeps == 24 and cfg.worlds == 1 and cfg.device == "cpu"
    assert episode_sim_config({}, "cpu", "helix") == SimConfig(worlds=1, device="cpu", thread="helix")


def with_targets(episode: Path, out: Path, joint: int, values) -> Path:
    """A copy of `episode` at `out` whose trial 0 commands `values` (one per frame, or one for
    all) for arm joint `joint` (0-based)."""
    ep = read_episode(episode)
    arrays = dict(ep.arrays)
    arrays["targets"] = arrays["targets"].copy()
    arrays["targets"][0, :, joint] = values
    return write_episode(out, {k: v for k, v in ep.metadata.items() if k not in ("format", "version")}, arrays)


def elbow_past_its_range(episode: Path, out: Path) -> Path:
    """The elbow's targets run from 2.9 to 3.4 rad, past its +-pi range."""
    return with_targets(episode, out, 2, np.linspace(2.9, 3.4, read_episode(episode).frames))


def test_export_refuses_a_failing_trajectory(demo_episode, tmp_path, capsys):
    out = tmp_path / "x.csv"
    with pytest.raises(SystemExit) as info:
        main(["export-trajectory", str(demo_episode), str(out), "--trial", "3"])
    assert info.value.code == 2
    assert "--trial 3 is not in" in capsys.readouterr().err
    bad = elbow_past_its_range(demo_episode, tmp_path / "bad.npz")
    assert main(["export-trajectory", str(bad), str(out)]) == 1
    err = capsys.readouterr().err
    assert "refusing to write" in err and "joint 3 leaves its range" in err
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_a_joint_held_at_its_limit_in_float32_exports_at_the_limit(demo_episode, tmp_path):
    """The simulator stores 2 pi as float32 (6.2831855, 2.4e-7 rad beyond it): a wrist held at
    its limit is exported at the limit, not refused."""
    assert float(np.float32(-2 * np.pi)) < -2 * np.pi
    held = with_targets(demo_episode, tmp_path / "held.npz", 5, np.float32(-2 * np.pi))  # the wrist held at its lower limit throughout
    out = tmp_path / "held.csv"
    assert main(["export-trajectory", str(held), str(out), *DEMO_LIMITS]) == 0
    wrist = np.loadtxt(out, delimiter=",", skiprows=1)[:, 6]
    assert wrist.min() == -2 * np.pi


class FakeRTDE:
    """Stands in for ur_rtde's RTDEControlInterface and records what it is asked to do."""

    def __init__(self, host, fail_at=None):
        self.host, self.calls, self.fail_at, self.n = host, [], fail_at, 0

    def moveJ(self, q, speed, acceleration):
        self.calls.append(("moveJ", list(q), speed, acceleration))

    def initPeriod(self):
        return self.n

    def servoJ(self, q, velocity, acceleration, dt, lookahead, gain):
        if self.fail_at is not None and self.n == self.fail_at:
            raise KeyboardInterrupt
        self.n += 1
        self.calls.append(("servoJ", list(q), dt))

    def waitPeriod(self, t):
        self.calls.append(("waitPeriod", t))

    def servoStop(self):
        self.calls.append(("servoStop",))

    def stopScript(self):
        self.calls.append(("stopScript",))


def test_play_ur_against_a_stand_in(demo_episode, tmp_path):
    out = tmp_path / "demo.csv"
    assert main(["export-trajectory", str(demo_episode), str(out), *DEMO_LIMITS]) == 0
    data = read_trajectory_csv(out)
    lines = []
    summary = play_ur(out, "10.0.0.2", execute=False, rtde_factory=lambda h: pytest.fail("dry run built an interface"), out=lines.append)
    assert not summary["executed"] and "dry run" in lines[0]

    robots = []
    play_ur(out, "10.0.0.2", execute=True, rtde_factory=lambda h: robots.append(FakeRTDE(h)) or robots[-1])
    calls = robots[0].calls
    assert robots[0].host == "10.0.0.2"
    assert calls[0] == ("moveJ", data[0, 1:7].tolist(), APPROACH_SPEED, pytest.approx(0.3))  # the slow approach first
    servo = [c for c in calls if c[0] == "servoJ"]
    assert len(servo) == len(data) and all(c[2] == pytest.approx(1 / 480) for c in servo)
    np.testing.assert_allclose([c[1] for c in servo], data[:, 1:7])
    assert calls[-2:] == [("servoStop",), ("stopScript",)]

    # Ctrl-C halfway: the robot is still stopped.
    robots.clear()
    with pytest.raises(KeyboardInterrupt):
        play_ur(out, "10.0.0.2", execute=True, rtde_factory=lambda h: robots.append(FakeRTDE(h, fail_at=100)) or robots[-1])
    assert robots[0].calls[-2:] == [("servoStop",), ("stopScript",)]
    assert sum(c[0] == "servoJ" for c in robots[0].calls) == 100


def test_play_ur_cli_is_a_dry_run_by_default(demo_episode, tmp_path, capsys):
    out = tmp_path / "demo.csv"
    assert main(["export-trajectory", str(demo_episode), str(out), *DEMO_LIMITS]) == 0
    capsys.readouterr()
    assert main(["play-ur", str(out), "--host", "192.0.2.1"]) == 0  # no robot needed: nothing is sent
    captured = capsys.readouterr()
    assert "dry run" in captured.err and "--execute" in captured.err
    assert json.loads(captured.out.strip().splitlines()[-1])["executed"] is False


class FakeReceive:
    """Stands in for ur_rtde's RTDEReceiveInterface's file recorder."""

    def __init__(self, host, calls):
        self.host, self.calls = host, calls

    def startFileRecording(self, path, variables):
        self.calls.append(("startFileRecording", path, list(variables)))

    def stopFileRecording(self):
        self.calls.append(("stopFileRecording",))


def test_play_ur_records_the_joint_log_from_the_first_servoj_to_the_stop(demo_episode, tmp_path):
    out = tmp_path / "demo.csv"
    assert main(["export-trajectory", str(demo_episode), str(out), *DEMO_LIMITS]) == 0
    for fail_at in (None, 50):
        calls = []
        robot = FakeRTDE("10.0.0.2")
        robot.calls, robot.fail_at = calls, fail_at
        try:
            summary = play_ur(out, "10.0.0.2", execute=True, rtde_factory=lambda h: robot, record=tmp_path / "log.csv", receive_factory=lambda h: FakeReceive(h, calls))
        except KeyboardInterrupt:
            summary = None
        names = [c[0] for c in calls]
        assert names[:2] == ["moveJ", "startFileRecording"] and names[-1] == "stopFileRecording"  # after the stop, even on Ctrl-C
        assert calls[1][2] == ["timestamp", "target_q", "actual_q", "actual_qd"]
        assert names[-3:-1] == ["servoStop", "stopScript"]
        assert (summary is None) == (fail_at is not None)


def test_open_loop_replay_reports_each_trial_as_replay_trajectory_does(demo_episode, tmp_path, monkeypatch, capsys):
    """experiments/open_loop_replay.py: the export and replay of every trial, counted."""
    import runpy
    import sys

    out = tmp_path / "open-loop"
    script = Path(__file__).resolve().parents[1] / "experiments" / "open_loop_replay.py"
    monkeypatch.setattr(sys, "argv", ["open_loop_replay.py", "--episode", str(demo_episode), "--trials", "1", "--out", str(out), *DEMO_LIMITS])
    runpy.run_path(str(script), run_name="__main__")
    result = json.loads((out / "open_loop.json").read_text())
    trial = result["per_trial"][0]
    assert result["trials"] == 1 and result["limits"]["velocity"] == 2.8
    assert main(["replay-trajectory", str(out / "trajectories" / "trial-0.csv")]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert trial["nut_turns_open_loop"] == pytest.approx(report["nut_turns"], abs=1e-6)
    assert trial["open_loop_success"] == (report["nut_separated"] and report["nut_within_target_band"])
    assert result["open_loop_successes"] == int(trial["open_loop_success"])
    # The demo's scripted targets are followed closely: no joint more than 0.3 rad off its command.
    assert result["closed_loop_trials_with_a_joint_0.3_rad_off_its_command"] == 0


def test_open_loop_replay_counts_a_refused_export_as_a_failure(demo_episode, tmp_path, monkeypatch):
    """A trial whose trajectory the exporter refuses is one the real arm would not run: the
    benchmark reports it as an open-loop failure with the reason, and replays nothing for it."""
    import runpy
    import sys

    bad = elbow_past_its_range(demo_episode, tmp_path / "bad.npz")
    out = tmp_path / "open-loop"
    script = Path(__file__).resolve().parents[1] / "experiments" / "open_loop_replay.py"
    monkeypatch.setattr(sys, "argv", ["open_loop_replay.py", "--episode", str(bad), "--trials", "1", "--out", str(out), *DEMO_LIMITS])
    runpy.run_path(str(script), run_name="__main__")
    result = json.loads((out / "open_loop.json").read_text())
    assert result["export_refused"] == 1 and result["open_loop_successes"] == 0
    assert "joint 3 leaves its range" in result["per_trial"][0]["export_refused"]
    assert not (out / "trajectories" / "trial-0.csv").exists()
