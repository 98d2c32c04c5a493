"""The jerk-limited command profile: its stop law in closed form, its bounds under the trajectory
check, its lag, and the device kernel against the NumPy version."""

import json

import numpy as np
import pytest
import warp as wp

from warp_nutbolt.hardware.check import check_trajectory
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.kernels import jerk_limited as device_profile
from warp_nutbolt.sim import jerk_limited
from warp_nutbolt.sim.jerk_limited import profile_targets, stop_speed

DT = 1.0 / 480.0
ARM = np.array([1.0, 4.0, 40.0])  # export-trajectory's default speed, acceleration and jerk
FREE = (np.array([-np.inf]), np.array([np.inf]))


def stop_distance_by_integration(v: float, a_max: float, j_max: float, h: float = 1e-5) -> float:
    """Brake from speed v at zero acceleration as fast as the bounds allow (jerk -J to the
    acceleration bound or until half the speed is gone, hold, jerk +J back to zero), integrated
    in steps of h."""
    a_peak = min(a_max, np.sqrt(v * j_max))
    ramp = a_peak / j_max
    hold = max(0.0, v / a_peak - ramp)
    x, speed, acc = 0.0, v, 0.0
    steps = int(round((2 * ramp + hold) / h))
    for k in range(steps):
        t = k * h
        jerk = -j_max if t < ramp else 0.0 if t < ramp + hold else j_max
        x += speed * h + acc * h * h / 2 + jerk * h**3 / 6
        speed += acc * h + jerk * h * h / 2
        acc += jerk * h
    assert abs(speed) < 1e-3 * v  # at rest when the profile ends
    return x


@pytest.mark.parametrize("v", [0.1, 0.4, 0.7, 1.5])
def test_the_stop_speed_is_the_speed_whose_fastest_stop_covers_the_distance(v):
    """A = 4, J = 40: 0.1 rad/s stops without reaching the acceleration bound, 0.4 just at it
    (A^2 / J), 0.7 and 1.5 hold it."""
    d = stop_distance_by_integration(v, 4.0, 40.0)
    assert stop_speed(np.array(d), 4.0, 40.0) == pytest.approx(v, rel=1e-3)


def step_response(distance: float, seconds: float = 10.0) -> np.ndarray:
    commands = np.array([[distance]])
    return profile_targets(commands, np.zeros(1), ARM[None], int(seconds / DT), DT, *FREE)[:, 0]


def trajectory(joint0: np.ndarray) -> np.ndarray:
    """Check-trajectory's columns: time, six joints (joint 1 moving, from where its profile
    started), the gripper at rest."""
    q = np.concatenate([[joint0[0]], joint0])
    data = np.zeros((len(q), 8))
    data[:, 0] = np.arange(len(q)) * DT
    data[:, 1] = q
    return data


def test_a_step_stays_within_the_bounds_overshoots_little_and_settles():
    q = step_response(1.0)
    result = check_trajectory(trajectory(q), 480.0, MotionLimits())
    assert result.ok, result.violations
    assert q.max() - 1.0 < 3e-3  # 2.6 mrad
    assert q[-1] == pytest.approx(1.0, abs=1e-12)  # at rest on the command, not circling it
    # It takes what the bounds need: at least the 1.25 s of a time-optimal 1 rad move
    # (1 s at 1 rad/s plus 0.25 s to reach it and stop), and rests within 2 s.
    assert 1.25 < np.argmax(q > 0.99) * DT and np.argmax(np.abs(q - 1.0) < 1e-9) * DT < 2.0


def test_a_ramp_is_followed_at_its_speed_a_braking_distance_behind():
    """At 0.7 rad/s, a command stepping 0.035 rad every 24 physics steps (the policy's at 20 Hz)
    is followed at its speed, behind it by the distance the plan needs to stop from there
    (BRAKE x the bounds: 0.7/2 (0.7/2 + 2/20) = 0.1575 rad)."""
    commands = (-3.5 + np.arange(1, 201) * 0.035)[:, None]  # -3.5 to 3.5 rad, within joint 1's range
    q = profile_targets(commands, np.array([-3.5]), ARM[None], 24, DT, *FREE)[:, 0]
    reference = np.repeat(commands[:, 0], 24)
    steady = slice(2400, None)
    speed = np.diff(q)[steady] / DT
    assert speed.mean() == pytest.approx(0.7, abs=1e-3)
    a, j = jerk_limited.BRAKE * ARM[1], jerk_limited.BRAKE * ARM[2]
    assert (reference - q)[steady].mean() == pytest.approx(0.35 * (0.7 / a + a / j), abs=2e-3)
    assert check_trajectory(trajectory(q), 480.0, MotionLimits()).ok


def test_a_finger_stops_at_rest_at_its_end_stop():
    """Closing from 20 mm to 0 overshoots below 0 unconstrained; at the end stop it rests at 0."""
    bounds = np.array([[0.15, 1.0, 10.0]])
    free = profile_targets(np.zeros((1, 1)), np.array([0.02]), bounds, 2400, DT, *FREE)[:, 0]
    stopped = profile_targets(np.zeros((1, 1)), np.array([0.02]), bounds, 2400, DT, np.zeros(1), np.array([0.025]))[:, 0]
    assert free.min() < 0.0
    assert stopped.min() == 0.0 and stopped[-1] == 0.0
    first = np.argmax(stopped == 0.0)
    np.testing.assert_array_equal(stopped[:first], free[:first])


def test_the_settling_tail_ends_at_rest_at_the_last_command():
    commands = np.array([[0.3]])
    q = profile_targets(commands, np.zeros(1), ARM[None], 24, DT, *FREE, settle_steps=4800)
    assert 24 < len(q) < 24 + 4800
    assert abs(q[-1, 0] - 0.3) <= jerk_limited.SETTLED
    assert check_trajectory(trajectory(q[:, 0]), 480.0, MotionLimits()).ok


def test_the_device_kernel_follows_the_numpy_profile():
    """Six joints and a finger, random float32 commands every 24 steps for 4 s: the device's
    targets are the NumPy profile's, rounded to float32 (both integrate in float64)."""
    assert device_profile.BRAKE == jerk_limited.BRAKE and device_profile.CLOSING_STEPS == jerk_limited.CLOSING_STEPS
    rng = np.random.default_rng(0)
    start = np.array([0.0, -1.5, 1.5, -1.5, -1.5, 0.0, 0.02]).astype(np.float32).astype(np.float64)
    steps = rng.uniform(-0.035, 0.035, size=(80, 7))
    steps[:, 6] = rng.uniform(-0.0075, 0.0075, size=80)
    commands = start + np.cumsum(steps, axis=0)
    commands[:, 6] = np.clip(commands[:, 6], 0.0, 0.025)
    commands = commands.astype(np.float32).astype(np.float64)  # as the simulator holds them
    bounds = np.array([ARM] * 6 + [[0.15, 1.0, 10.0]])
    low = np.array([-np.inf] * 6 + [0.0])
    high = np.array([np.inf] * 6 + [0.025])
    want = profile_targets(commands, start, bounds, 24, DT, low, high)

    spec = device_profile.ProfileSpec()
    spec.dt, spec.arm, spec.finger, spec.stroke = DT, wp.vec3d(*ARM), wp.vec3d(0.15, 1.0, 10.0), 0.025
    arm_coords = wp.array(np.arange(6, dtype=np.int32)[None], dtype=wp.int32, device="cpu")
    finger_coords = wp.array(np.array([[6, 7]], dtype=np.int32), dtype=wp.int32, device="cpu")
    command = wp.zeros((1, 7), dtype=float, device="cpu")
    profile = wp.zeros((1, 7), dtype=wp.vec3d, device="cpu")
    targets = wp.zeros(8, dtype=float, device="cpu")
    command.assign(start[None].astype(np.float32))
    wp.launch(device_profile.rest_profile_kernel, dim=1, inputs=[wp.ones(1, dtype=wp.int32, device="cpu"), command], outputs=[profile], device="cpu")
    got = np.empty_like(want)
    for k, c in enumerate(commands):
        command.assign(c[None].astype(np.float32))
        for s in range(24):
            wp.launch(device_profile.track_profile_kernel, dim=1, inputs=[spec, command, arm_coords, finger_coords], outputs=[profile, targets], device="cpu")
            t = targets.numpy()
            got[k * 24 + s] = np.concatenate([t[:6], t[6:7]])
            assert t[6] == t[7]
    np.testing.assert_allclose(got, want.astype(np.float32), rtol=0, atol=1e-6)


JERK_LIMITED = {"command_profile": "jerk-limited"}  # the profile at export-trajectory's default bounds


@pytest.fixture(scope="module")
def profiled_run(tmp_path_factory):
    """The scripted expert for 40 policy steps with the profile, recorded, and the same run
    again with the PD targets read after every policy step (CPU runs repeat exactly)."""
    from warp_nutbolt.evaluation.recorder import record_expert
    from warp_nutbolt.experts.unscrew_expert import PushUnscrewExpert
    from warp_nutbolt.tasks.make_env import make_env

    path = record_expert(tmp_path_factory.mktemp("jl") / "expert.npz", trials=1, seed=5, steps=40, robot=JERK_LIMITED)
    env = make_env(device="cpu", worlds=1, seed=5, robot=JERK_LIMITED)
    expert = PushUnscrewExpert(env)
    expert.reset()
    obs = env.reset()
    arm, finger = env.idx["arm_coords"].numpy()[0], env.idx["finger_coords"].numpy()[0, 0]
    targets = []
    for _ in range(40):
        obs, *_ = env.step(expert.act(obs))
        t = env.sim.control.joint_target_q.numpy()
        targets.append(np.concatenate([t[arm], [2.0 * t[finger]]]))
    return path, np.array(targets), env.sim_cfg


def test_the_exported_file_holds_the_simulators_own_targets(profiled_run):
    """Row 6k of the file (120 Hz, 6 physics steps per policy step) is the PD target the
    simulator had at the end of policy step k, to float32 rounding; the file passes the check."""
    from warp_nutbolt.hardware.export import profile_samples
    from warp_nutbolt.io.episode_file import read_episode

    path, targets, cfg = profiled_run
    samples, clip_stats = profile_samples(read_episode(path), 0, 1.0 / cfg.physics_dt, MotionLimits())
    assert clip_stats["clipped_steps"] == 0
    steps = cfg.substeps
    np.testing.assert_allclose(samples[steps : 41 * steps : steps, 1:], targets, rtol=0, atol=2e-6)
    assert np.abs(np.diff(targets[:, :6], axis=0)).max() > 0.01  # the arm moved
    result = check_trajectory(samples, 1.0 / cfg.physics_dt, MotionLimits())
    assert result.ok, result.violations


def test_export_of_a_profiled_episode_refuses_another_rate_or_looser_bounds(profiled_run, tmp_path, capsys):
    from warp_nutbolt.cli.main import main

    path, _, cfg = profiled_run
    rate = f"{1.0 / cfg.physics_dt:g}"
    out = tmp_path / "jl.csv"
    assert main(["export-trajectory", str(path), str(out), "--rate", rate]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["planner"] == "the simulator's jerk-limited command profile" and side["rate_hz"] == float(rate)
    assert main(["check-trajectory", str(out)]) == 0
    capsys.readouterr()
    for argv, message in ((["480.csv", "--rate", "480"], f"--rate {rate}"), (["slow.csv", "--rate", rate, "--acceleration", "2"], "--acceleration 2 < the profile's 4")):
        with pytest.raises(SystemExit) as info:
            main(["export-trajectory", str(path), str(tmp_path / argv[0]), *argv[1:]])
        assert info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "480.csv").exists() and not (tmp_path / "slow.csv").exists()


@pytest.mark.parametrize(
    ("robot", "message"),
    [({"command_profile": "smooth"}, "allowed: min-jerk, jerk-limited"), ({"profile_jerk": 0.0}, "robot.profile_jerk=0.0 must be positive")],
)
def test_a_bad_profile_setting_is_refused_by_name(robot, message):
    from warp_nutbolt.config.from_dict import config_from_dict
    from warp_nutbolt.config.sim import ConfigError, SimConfig

    with pytest.raises(ConfigError, match=message):
        config_from_dict(SimConfig, {"robot": robot})
