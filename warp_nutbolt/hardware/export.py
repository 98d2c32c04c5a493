"""Export one trial's 20 Hz targets as a clipped, jerk-limited trajectory for a real UR5e.

1. Clip: consecutive arm targets may differ by at most `clip_per_step` per joint; a larger change
   is cut to that size and the clipped targets carry on from the cut value (the paper clipped
   large joint changes to avoid path-deviation safety stops).
2. Up-sample with ruckig, online, at `rate`: every cycle the target is the waypoint `lookahead`
   20 Hz steps beyond the one now due, to be reached at rest, and ruckig keeps velocity,
   acceleration and jerk within the limits, all joints and the gripper arriving together. Retargeted
   every cycle, the arm never stops on the way; aiming ahead makes up for the time the limits
   take to reach a speed. (`lookahead=0` is the former plan: the waypoint now due, passed with the
   velocity of the segment after it. From rest, arriving at speed a short way off needs a run-up,
   so under tight acceleration bounds the arm first turned the wrong way, then lagged its 20 Hz
   path: docs/reproduction.md.) Where a waypoint
   comes while the gripper still moves it may run past its range: it then stops at its end stop,
   as the Hand-E does. The last waypoint is approached to rest.
3. Check (hardware.check) and write only a passing trajectory: CSV (time, q1..q6 [rad], gripper
   total opening [m]) and a JSON sidecar, both atomically.

An episode recorded with `robot.command_profile = "jerk-limited"` is not re-planned: its arm
already moved within speed, acceleration and jerk bounds at every physics step, so step 2 is
the simulator's own profile recomputed (`profile_samples`), at the physics rate, and a real arm
(or replay-trajectory) gets the targets the policy acted through in closed loop.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.hardware.check import COLUMNS, CheckResult, TrajectoryError, check_trajectory
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.hardware.sidecar import episode_sim_config, sidecar_path
from warp_nutbolt.io.atomic_write import write_text_atomic

ROUNDING_SLACK_RAD = 1e-6
"""A step over the limit by no more than this is not counted as clipped (it is still cut): a
policy trained at the export's own step bound writes steps of exactly the limit, which float32
targets near 1 rad miss by a few 1e-7 rad."""


def clip_targets(targets: np.ndarray, limit: float) -> tuple[np.ndarray, dict]:
    """Rate-limit arm targets [F, 6]; returns the clipped targets and statistics per joint."""
    out = targets.copy()
    clipped = np.zeros(targets.shape[1], dtype=int)
    excess = np.zeros(targets.shape[1])
    for k in range(1, len(out)):
        step = targets[k] - out[k - 1]
        over = np.abs(step) > limit + ROUNDING_SLACK_RAD
        clipped += over
        excess = np.maximum(excess, np.abs(step) - limit)
        out[k] = out[k - 1] + np.clip(step, -limit, limit)
    return out, {"clipped_steps_per_joint": clipped.tolist(), "max_excess_rad_per_joint": excess.tolist(), "clipped_steps": int(clipped.sum())}


FLOAT32_SLACK_RAD = 1e-6
"""The simulator holds a joint at its limit in float32, which lies up to 2.4e-7 rad beyond the
float64 limit (2 pi rounds to 6.2831855): a target within this of a limit is the limit."""


def onto_the_limits(arm: np.ndarray, limits: MotionLimits) -> np.ndarray:
    """Arm targets [F, 6] with those within FLOAT32_SLACK_RAD beyond a joint limit set onto it;
    farther beyond stays, for the check to refuse."""
    lower, upper = np.asarray(limits.joint_lower), np.asarray(limits.joint_upper)
    arm = np.where((arm < lower) & (arm >= lower - FLOAT32_SLACK_RAD), lower, arm)
    return np.where((arm > upper) & (arm <= upper + FLOAT32_SLACK_RAD), upper, arm)


DEFAULT_LOOKAHEAD = 3
"""Waypoints aimed beyond the one due: fewer lag the 20 Hz path, more cut its corners (the
comparison at the default limits is in docs/reproduction.md)."""


def passing_velocities(waypoints: np.ndarray, waypoint_dt: float, cap: np.ndarray) -> np.ndarray:
    """The former plan's velocity at each waypoint [F, D]: the next segment's, within `cap`, and
    rest at the last."""
    v = np.zeros_like(waypoints)
    v[:-1] = np.clip(np.diff(waypoints, axis=0) / waypoint_dt, -cap, cap)
    # The gripper stops at each waypoint: passing through with speed would overshoot its stops.
    v[:, 6:] = 0.0
    return v


def upsample(waypoints: np.ndarray, waypoint_dt: float, rate: float, limits: MotionLimits, max_settle_s: float = 10.0, lookahead: int = DEFAULT_LOOKAHEAD) -> np.ndarray:
    """Jerk-limited samples [S, 1 + D] (time, positions) through waypoints [F, D] at `rate`
    (D = 7: six joints and the gripper opening, whose end stops hold it in [0, gripper_max]),
    aiming `lookahead` waypoints beyond the one due (0: the former plan, module docstring)."""
    if lookahead < 0:
        raise ConfigError(f"lookahead {lookahead} is negative; give 0 or more waypoints")
    from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError

    dofs = waypoints.shape[1]
    dt = 1.0 / rate
    otg, inp, out = Ruckig(dofs, dt), InputParameter(dofs), OutputParameter(dofs)
    vel, acc, jerk = limits.per_dof()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = vel[:dofs], acc[:dofs], jerk[:dofs]
    inp.current_position = waypoints[0].tolist()
    inp.current_velocity = [0.0] * dofs
    inp.current_acceleration = [0.0] * dofs
    # Each waypoint is reached at rest when aiming ahead, or passed at the next segment's speed.
    pass_v = np.zeros_like(waypoints) if lookahead else passing_velocities(waypoints, waypoint_dt, np.asarray(vel[:dofs]))
    rows = [[0.0, *waypoints[0]]]
    t, last = 0.0, len(waypoints) - 1
    end = last * waypoint_dt + max_settle_s
    while t < end:
        k = min(int(np.floor(t / waypoint_dt + 1e-9)) + 1, last)
        inp.target_velocity = pass_v[k].tolist()
        inp.target_acceleration = [0.0] * dofs
        # Ruckig can throw for a reachable target from a state within the bounds, where its
        # profile search meets a rounding edge; aiming one waypoint nearer moves off that edge.
        farthest = min(k + lookahead, last)
        for aim in range(farthest, k - 1, -1):
            inp.target_position = waypoints[aim].tolist()
            try:
                result = otg.update(inp, out)
                break
            except RuckigError as err:
                failure = str(err).strip().splitlines()[0]
        else:
            raise TrajectoryError(f"ruckig could not plan towards waypoint {k} at t = {t:.4f} s, aiming {farthest - k} to 0 waypoints ahead ({failure}); try other --lookahead or motion limits")
        if result not in (Result.Working, Result.Finished):
            raise TrajectoryError(f"ruckig could not plan towards waypoint {k} at t = {t:.4f} s ({result})")
        out.pass_to_input(inp)
        if dofs > 6:
            # Retargeted while still closing (or opening), the gripper's plan can run past its
            # range: it stops there, at rest, as against the Hand-E's end stop.
            g = inp.current_position[6]
            if not 0.0 <= g <= limits.gripper_max:
                position, velocity, acceleration = list(inp.current_position), list(inp.current_velocity), list(inp.current_acceleration)
                position[6], velocity[6], acceleration[6] = min(max(g, 0.0), limits.gripper_max), 0.0, 0.0
                inp.current_position, inp.current_velocity, inp.current_acceleration = position, velocity, acceleration
        t = len(rows) * dt
        rows.append([t, *inp.current_position])
        if k == last and result == Result.Finished:
            break
    return np.asarray(rows)


def trial_waypoints(ep, trial: int, limits: MotionLimits) -> tuple[np.ndarray, dict]:
    """One trial's 20 Hz waypoints [F+1, 7] as the arm gets them (arm targets onto the limits and
    clipped, then the gripper's total opening), and the clipping statistics."""
    targets = ep["targets"][trial].astype(np.float64)  # [F+1, 7]: arm joints, finger opening
    arm, clip_stats = clip_targets(onto_the_limits(targets[:, :6], limits), limits.clip_per_step)
    gripper = np.clip(2.0 * targets[:, 6:7], 0.0, limits.gripper_max)  # total opening of both fingers
    return np.concatenate([arm, gripper], axis=1), clip_stats


def profile_samples(ep, trial: int, rate: float, limits: MotionLimits, max_settle_s: float = 10.0) -> tuple[np.ndarray, dict]:
    """Samples [S, 8] of a trial whose arm followed the jerk-limited command profile
    (robot.command_profile): the PD targets it had at every physics step, recomputed in float64
    from its 20 Hz commands (warp_nutbolt/sim/jerk_limited.py), then the profile settling on the last
    command; and the clipping statistics. Refuses a rate other than the physics rate, and bounds
    looser than `limits`: such a file would not be what the policy's simulation did."""
    from warp_nutbolt.sim.jerk_limited import profile_bounds, profile_targets

    cfg = episode_sim_config(ep.metadata, "cpu", "helix")
    bounds, low, high = profile_bounds(cfg)
    physics_rate = 1.0 / cfg.physics_dt
    if abs(rate - physics_rate) > 1e-6 * physics_rate:
        raise ConfigError(f"the episode's arm followed its jerk-limited profile at its physics rate, {physics_rate:g} Hz; export it with --rate {physics_rate:g}")
    looser = [
        f"--{flag} {given:g} < the profile's {trained:g}"
        for flag, given, trained in (("velocity", limits.velocity, bounds[0, 0]), ("acceleration", limits.acceleration, bounds[0, 1]),
                                     ("jerk", limits.jerk, bounds[0, 2]), ("gripper speed", limits.gripper_velocity, 2.0 * bounds[6, 0]))
        if given < trained
    ]  # fmt: skip
    if looser:
        raise ConfigError(f"the episode's arm moved within a looser profile than these limits ({'; '.join(looser)}): give at least the profile's bounds, or record with a tighter robot.profile_*")
    waypoints, clip_stats = trial_waypoints(ep, trial, limits)
    commands = np.concatenate([waypoints[:, :6], ep["targets"][trial][:, 6:7].astype(np.float64)], axis=1)  # the fingers in their own units
    start = commands[0].astype(np.float32).astype(np.float64)  # the profile starts at rest on the reset's float32 command
    targets = profile_targets(commands[1:], start, bounds, cfg.substeps, cfg.physics_dt, low, high, settle_steps=int(max_settle_s * physics_rate))
    positions = np.concatenate([start[None], targets], axis=0)
    positions[:, 6] = np.clip(2.0 * positions[:, 6], 0.0, limits.gripper_max)  # total opening of both fingers
    times = np.arange(len(positions)) * cfg.physics_dt
    return np.concatenate([times[:, None], positions], axis=1), clip_stats


def follows_profile(ep) -> bool:
    """Whether the episode's arm followed the jerk-limited command profile (robot.command_profile)."""
    return (ep.metadata.get("sim_config") or {}).get("robot", {}).get("command_profile") == "jerk-limited"


def export_trajectory(episode_path: Path, out: Path, trial: int = 0, rate: float = 480.0, limits: MotionLimits = MotionLimits(), lookahead: int = DEFAULT_LOOKAHEAD) -> tuple[Path, CheckResult]:
    from warp_nutbolt.io.episode_file import read_episode

    ep = read_episode(episode_path)
    if not 0 <= trial < ep.trials:
        raise ConfigError(f"--trial {trial} is not in {episode_path} (it holds trials 0..{ep.trials - 1})")
    profiled = follows_profile(ep)
    if profiled:
        samples, clip_stats = profile_samples(ep, trial, rate, limits)
    else:
        waypoints, clip_stats = trial_waypoints(ep, trial, limits)
        samples = upsample(waypoints, ep.metadata["policy_dt"], rate, limits, lookahead=lookahead)
    result = check_trajectory(samples, rate, limits)
    if not result.ok:
        raise TrajectoryError(f"refusing to write {out}: the trajectory fails its check: {result.violations[0]}")
    out = Path(out)
    header = ",".join(COLUMNS)
    # Full precision: the check differentiates the file three times at 480 Hz, where rounding to
    # 1e-9 rad would already read as 0.2 rad/s^3 of jerk.
    body = "\n".join(",".join(f"{x:.17g}" for x in row) for row in samples)
    write_text_atomic(out, header + "\n" + body + "\n")
    nut = ep.metadata["nut_body"]
    sidecar = {
        "source_episode": str(episode_path),
        "trial": trial,
        "rate_hz": rate,
        "samples": len(samples),
        "duration_s": float(samples[-1, 0]),
        "waypoint_dt_s": ep.metadata["policy_dt"],
        "limits": dataclasses.asdict(limits),
        "planner": "the simulator's jerk-limited command profile" if profiled else "ruckig",
        "lookahead_waypoints": None if profiled else lookahead,
        "clipping": clip_stats,
        "check": {"ok": result.ok, "violations": result.violations, "peaks": result.peaks},
        "start_nut_pose": ep["body_q"][trial, 0, nut].astype(float).tolist(),
        "start_nut_turns": float(ep["nut_turns"][trial, 0]),
        "episode_nut_turns": float(ep["nut_turns"][trial, -1]),
        "gripper_column": "total Hand-E opening [m] (2 x the simulated finger opening)",
        # What replay-trajectory rebuilds the episode's world from and judges the nut by.
        "sim_config": ep.metadata.get("sim_config"),
        "target": ep.metadata.get("target"),
        "separation_band": ep.metadata.get("separation_band"),
    }
    write_text_atomic(sidecar_path(out), json.dumps(sidecar, indent=2) + "\n")
    return out, result

