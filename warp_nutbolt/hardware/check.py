"""Check an exported trajectory: time, ranges, wrist rotation, velocity, acceleration, jerk, finiteness."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from warp_nutbolt.hardware.limits import MotionLimits

TOLERANCE = 1e-6
"""Relative slack on the derivative bounds: finite differences of a trajectory that meets its
bounds exactly can exceed them by rounding."""
COLUMNS = ("time", "q1", "q2", "q3", "q4", "q5", "q6", "gripper")


MIN_SAMPLES = 4
"""Jerk is a third difference: fewer samples leave it unchecked."""


class TrajectoryError(ValueError):
    """A trajectory that fails its check (or cannot be planned)."""


class TrajectoryFileError(TrajectoryError):
    """A file that is not a trajectory at all (header, shape, too short): bad input, exit 2."""


@dataclass
class CheckResult:
    rate: float
    samples: int
    violations: list[str] = field(default_factory=list)
    peaks: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.violations


def check_trajectory(data: np.ndarray, rate: float, limits: MotionLimits) -> CheckResult:
    """`data` [S, 8]: time, six joints [rad], gripper opening [m]. Violations in the order checked."""
    res = CheckResult(rate=rate, samples=len(data))
    v = res.violations
    if data.ndim != 2 or data.shape[1] != len(COLUMNS):
        v.append(f"expected {len(COLUMNS)} columns ({', '.join(COLUMNS)}), got shape {data.shape}")
        return res
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        v.append(f"non-finite value in row {row}, column {COLUMNS[col]}")
        return res
    if len(data) < MIN_SAMPLES:
        v.append(f"only {len(data)} samples; need at least {MIN_SAMPLES}")
        return res
    t, q, g = data[:, 0], data[:, 1:7], data[:, 7]
    dt = 1.0 / rate
    steps = np.diff(t)
    off = np.flatnonzero(np.abs(steps - dt) > 1e-6 * dt + 1e-9)
    if off.size:
        k = off[0]
        v.append(f"time is not monotonic at {rate:g} Hz: row {k + 1} is {steps[k]:.9f} s after row {k} (expected {dt:.9f})")
    lower, upper = np.asarray(limits.joint_lower), np.asarray(limits.joint_upper)
    for j in range(6):
        if q[:, j].min() < lower[j] or q[:, j].max() > upper[j]:
            k = int(np.argmax((q[:, j] < lower[j]) | (q[:, j] > upper[j])))
            v.append(f"joint {j + 1} leaves its range [{lower[j]:.4f}, {upper[j]:.4f}] rad at row {k}: {q[k, j]:.4f}")
    wrist = q[:, 5].max() - q[:, 5].min()
    res.peaks["wrist_rotation_rad"] = float(wrist)
    if wrist > upper[5] - lower[5]:
        v.append(f"total wrist rotation {wrist:.4f} rad exceeds the joint's range {upper[5] - lower[5]:.4f} rad")
    if g.min() < -1e-9 or g.max() > limits.gripper_max + 1e-9:
        v.append(f"gripper opening leaves [0, {limits.gripper_max}] m: {g.min():.5f} .. {g.max():.5f}")
    vel, acc, jerk = limits.per_dof()
    # The gripper column is a position command to a device with its own motion profile (and it
    # stops dead at its end stops): its speed is bounded, its acceleration and jerk are the
    # Hand-E's business.
    acc, jerk = acc[:6], jerk[:6]
    for order, (name, bound) in enumerate((("velocity", vel), ("acceleration", acc), ("jerk", jerk)), start=1):
        x = data[:, 1 : 1 + len(bound)]
        d = np.diff(x, n=order, axis=0) / dt**order
        peak = np.abs(d).max(axis=0)
        res.peaks[f"{name}_peak"] = peak.tolist()
        over = np.flatnonzero(peak > np.asarray(bound) * (1 + TOLERANCE) + 1e-9)
        for j in over:
            k = int(np.argmax(np.abs(d[:, j])))
            dof = f"joint {j + 1}" if j < 6 else "gripper"
            v.append(f"{dof} {name} {d[k, j]:.4f} at row {k} exceeds the bound {bound[j]:g}")
    return res


def read_trajectory_csv(path) -> np.ndarray:
    """The samples [S, 8] of a trajectory CSV; TrajectoryFileError naming what is wrong with it."""
    import warnings

    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
        if tuple(header) != COLUMNS:
            raise TrajectoryFileError(f"{path}: header is {','.join(header)!r}; expected {','.join(COLUMNS)!r}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body: reported below, not as a NumPy warning
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as err:
        if isinstance(err, TrajectoryError):
            raise
        raise TrajectoryFileError(f"{path}: cannot read a trajectory ({err})") from None
    if len(data) < MIN_SAMPLES or data.shape[1] != len(COLUMNS):
        raise TrajectoryFileError(
            f"{path}: {len(data)} rows of {data.shape[1]} values; a trajectory has at least {MIN_SAMPLES} rows of {len(COLUMNS)} "
            "(export one with `warp-nutbolt export-trajectory`)"
        )
    return data
