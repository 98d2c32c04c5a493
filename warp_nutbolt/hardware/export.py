"""Export one trial's 20 Hz targets as a clipped, jerk-limited trajectory for a real UR5e.

1. Clip: consecutive arm targets may differ by at most `clip_per_step` per joint; a larger change
   is cut to that size and the clipped targets carry on from the cut value (the paper clipped
   large joint changes to avoid path-deviation safety stops).
2. Up-sample the arm with ruckig, online, at `rate`: every cycle the target is the next 20 Hz
   waypoint, with the velocity of the segment after it, so the arm passes each waypoint moving,
   and ruckig keeps velocity, acceleration and jerk within the limits. The last waypoint is
   approached to rest. The gripper column is the Hand-E's position command, not a servo stream:
   its 20 Hz commands blended linearly between waypoints (as the simulation blends its finger
   targets), rate-limited to the gripper's speed. (Planned with the arm, a gripper retargeted
   every 50 ms while moving overshot its end stops.)
3. Check (hardware.check) and write only a passing trajectory: CSV (time, q1..q6 [rad], gripper
   total opening [m]) and a JSON sidecar, both atomically.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from warp_nutbolt.atomic_write import write_text_atomic
from warp_nutbolt.config import ConfigError
from warp_nutbolt.hardware.check import COLUMNS, CheckResult, TrajectoryError, check_trajectory
from warp_nutbolt.hardware.limits import MotionLimits


def clip_targets(targets: np.ndarray, limit: float) -> tuple[np.ndarray, dict]:
    """Rate-limit arm targets [F, 6]; returns the clipped targets and statistics per joint."""
    out = targets.copy()
    clipped = np.zeros(targets.shape[1], dtype=int)
    excess = np.zeros(targets.shape[1])
    for k in range(1, len(out)):
        step = targets[k] - out[k - 1]
        over = np.abs(step) > limit
        clipped += over
        excess = np.maximum(excess, np.abs(step) - limit)
        out[k] = out[k - 1] + np.clip(step, -limit, limit)
    return out, {"clipped_steps_per_joint": clipped.tolist(), "max_excess_rad_per_joint": excess.tolist(), "clipped_steps": int(clipped.sum())}


def upsample(waypoints: np.ndarray, waypoint_dt: float, rate: float, limits: MotionLimits, max_settle_s: float = 10.0) -> np.ndarray:
    """Samples [S, 8] (time, six joints, gripper) at `rate` through waypoints [F, 7] (six joints,
    gripper opening): the arm jerk-limited, the gripper rate-limited (module docstring)."""
    from ruckig import InputParameter, OutputParameter, Result, Ruckig

    arm = waypoints[:, :6]
    dofs = arm.shape[1]
    dt = 1.0 / rate
    otg, inp, out = Ruckig(dofs, dt), InputParameter(dofs), OutputParameter(dofs)
    vel, acc, jerk = limits.arm_bounds()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = vel, acc, jerk
    inp.current_position = arm[0].tolist()
    inp.current_velocity = [0.0] * dofs
    inp.current_acceleration = [0.0] * dofs
    segment_v = np.diff(arm, axis=0) / waypoint_dt
    cap = np.asarray(vel)
    rows = [arm[0]]
    t, last = 0.0, len(arm) - 1
    end = last * waypoint_dt + max_settle_s
    while t < end:
        k = min(int(np.floor(t / waypoint_dt + 1e-9)) + 1, last)
        inp.target_position = arm[k].tolist()
        inp.target_velocity = np.clip(segment_v[k], -cap, cap).tolist() if k < last else [0.0] * dofs
        inp.target_acceleration = [0.0] * dofs
        result = otg.update(inp, out)
        if result not in (Result.Working, Result.Finished):
            raise TrajectoryError(f"ruckig could not plan towards waypoint {k} at t = {t:.4f} s ({result})")
        out.pass_to_input(inp)
        t = len(rows) * dt
        rows.append(out.new_position)
        if k == last and result == Result.Finished:
            break
    # The arm at rest at its last waypoint while the gripper, if still moving, reaches its own.
    max_step = limits.gripper_velocity * dt
    command = np.interp(np.arange(len(rows)) * dt, np.arange(len(waypoints)) * waypoint_dt, waypoints[:, 6])
    grip = rate_limited(command, max_step)
    catch_up = int(np.ceil(abs(waypoints[-1, 6] - grip[-1]) / max_step - 1e-9))
    rows += [rows[-1]] * catch_up
    grip = rate_limited(np.concatenate([command, np.full(catch_up, waypoints[-1, 6])]), max_step)
    return np.column_stack([np.arange(len(rows)) * dt, np.asarray(rows), grip])


def rate_limited(x: np.ndarray, max_step: float) -> np.ndarray:
    """x followed with at most `max_step` of change per sample (stays within x's own range)."""
    out = np.empty_like(x)
    out[0] = x[0]
    for i in range(1, len(x)):
        out[i] = out[i - 1] + np.clip(x[i] - out[i - 1], -max_step, max_step)
    return out


def export_trajectory(episode_path: Path, out: Path, trial: int = 0, rate: float = 480.0, limits: MotionLimits = MotionLimits()) -> tuple[Path, CheckResult]:
    from warp_nutbolt.episode_file import read_episode

    ep = read_episode(episode_path)
    if not 0 <= trial < ep.trials:
        raise ConfigError(f"--trial {trial} is not in {episode_path} (it holds trials 0..{ep.trials - 1})")
    targets = ep["targets"][trial].astype(np.float64)  # [F+1, 7]: arm joints, finger opening
    arm, clip_stats = clip_targets(targets[:, :6], limits.clip_per_step)
    gripper = np.clip(2.0 * targets[:, 6:7], 0.0, limits.gripper_max)  # total opening of both fingers
    samples = upsample(np.concatenate([arm, gripper], axis=1), ep.metadata["policy_dt"], rate, limits)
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


def sidecar_path(csv: Path) -> Path:
    return Path(csv).with_suffix(".json")
