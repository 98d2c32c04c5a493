"""Joint logs for system identification.

A log is a `.csv` with the header below, or an `.npz` with arrays `time` [T], `target` [T, 6],
`q` [T, 6] and `qd` [T, 6]: time [s] (strictly increasing, constant step), the commanded joint
targets [rad] (a UR5e RTDE recording's `target_q`), and the measured joint positions [rad] and
velocities [rad/s] (`actual_q`, `actual_qd`).

It may also be the CSV that ur_rtde's `RTDEReceiveInterface.startFileRecording` writes: one
header row naming each recorded variable, vectors as `name_0` .. `name_5` (`timestamp`,
`target_q_0`.., `actual_q_0`.., `actual_qd_0`..; other columns are ignored), one row per period
of its recorder thread. That thread samples the latest robot state on its own clock, so a state
can be written twice or a controller period skipped: rows that repeat the previous timestamp
are dropped, and a time step that is not a whole number of controller periods is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_nutbolt.io.atomic_write import atomic_file

COLUMNS = ("time", *[f"target_q{j}" for j in range(1, 7)], *[f"q{j}" for j in range(1, 7)], *[f"qd{j}" for j in range(1, 7)])


class LogError(ValueError):
    """A joint log that cannot be used, with the row and column at fault."""


@dataclass
class JointLog:
    time: np.ndarray
    target: np.ndarray
    q: np.ndarray
    qd: np.ndarray

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.time)))

    def table(self) -> np.ndarray:
        return np.column_stack([self.time, self.target, self.q, self.qd])


def validate(data: np.ndarray, source: str) -> JointLog:
    if data.ndim != 2 or data.shape[1] != len(COLUMNS):
        raise LogError(f"{source}: expected {len(COLUMNS)} columns ({', '.join(COLUMNS)}), got {data.shape[1] if data.ndim == 2 else data.shape}")
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise LogError(f"{source}: non-finite value in row {row}, column {COLUMNS[col]}")
    if len(data) < 10:
        raise LogError(f"{source}: only {len(data)} rows; a log needs at least 10")
    steps = np.diff(data[:, 0])
    back = np.flatnonzero(steps <= 0)
    if back.size:
        raise LogError(f"{source}: time does not increase at row {back[0] + 1} ({data[back[0] + 1, 0]} after {data[back[0], 0]})")
    uneven = np.flatnonzero(np.abs(steps - np.median(steps)) > 0.01 * np.median(steps))
    if uneven.size:
        raise LogError(f"{source}: the time step changes at row {uneven[0] + 1}; resample the log to a constant rate")
    return JointLog(time=data[:, 0], target=data[:, 1:7], q=data[:, 7:13], qd=data[:, 13:19])


def resample(log: JointLog, dt: float) -> JointLog:
    """The log at a constant step dt [s] from its first sample, time from 0 (linear interpolation)."""
    t = np.arange(0.0, log.time[-1] - log.time[0] + 1e-9, dt)
    src = log.time - log.time[0]

    def interp(a):
        return np.stack([np.interp(t, src, a[:, j]) for j in range(a.shape[1])], axis=1)

    return JointLog(time=t, target=interp(log.target), q=interp(log.q), qd=interp(log.qd))


RTDE_COLUMNS = ("timestamp", *[f"target_q_{j}" for j in range(6)], *[f"actual_q_{j}" for j in range(6)], *[f"actual_qd_{j}" for j in range(6)])
"""The columns of a ur_rtde recording that a log needs, in our column order."""


def read_rtde_recording(path: Path, header: list[str]) -> JointLog:
    """A ur_rtde startFileRecording CSV as a log at the controller's period (see the module docstring)."""
    missing = [c for c in RTDE_COLUMNS if c not in header]
    if missing:
        raise LogError(f"{path}: a ur_rtde recording needs {', '.join(missing)}; record with variables timestamp, target_q, actual_q, actual_qd")
    cols = [header.index(c) for c in RTDE_COLUMNS]
    rows = []
    with open(path) as f:
        next(f)
        for line_number, line in enumerate(f, start=2):
            if not line.strip():
                continue
            fields = line.rstrip("\n").split(",")
            if len(fields) != len(header):
                raise LogError(f"{path}: line {line_number} has {len(fields)} values; the header names {len(header)}")
            try:
                rows.append([float(fields[c]) for c in cols])
            except ValueError:
                bad = next(RTDE_COLUMNS[i] for i, c in enumerate(cols) if not _is_float(fields[c]))
                raise LogError(f"{path}: line {line_number}, column {bad}: {fields[header.index(bad)]!r} is not a number") from None
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(RTDE_COLUMNS))
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise LogError(f"{path}: line {row + 2}, column {RTDE_COLUMNS[col]}: non-finite value")
    line_of = np.arange(len(data)) + 2
    keep = np.concatenate([[True], np.diff(data[:, 0]) != 0])  # the recorder wrote one state twice
    data, line_of = data[keep], line_of[keep]
    if len(data) < 10:
        raise LogError(f"{path}: only {len(data)} distinct samples; a log needs at least 10")
    steps = np.diff(data[:, 0])
    back = np.flatnonzero(steps < 0)
    if back.size:
        raise LogError(f"{path}: timestamp goes back at line {line_of[back[0] + 1]} ({data[back[0] + 1, 0]} after {data[back[0], 0]})")
    period = float(steps.min())
    periods = steps / period
    off = np.flatnonzero(np.abs(periods - np.round(periods)) > 0.05)
    if off.size:
        k = off[0] + 1
        raise LogError(f"{path}: line {line_of[k]}: a time step of {steps[k - 1]:.6f} s is not a whole number of controller periods ({period:.6f} s)")
    recorded = JointLog(time=data[:, 0], target=data[:, 1:7], q=data[:, 7:13], qd=data[:, 13:19])
    return resample(recorded, period)  # skipped periods filled by linear interpolation, time from 0


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_log(path: Path) -> JointLog:
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such log")
    if path.suffix == ".npz":
        try:
            with np.load(path) as z:
                missing = [k for k in ("time", "target", "q", "qd") if k not in z.files]
                if missing:
                    raise LogError(f"{path}: arrays {missing} are missing (need time, target, q, qd)")
                data = np.column_stack([z["time"], z["target"], z["q"], z["qd"]])
        except (OSError, ValueError) as err:
            if isinstance(err, LogError):
                raise
            raise LogError(f"{path}: cannot read ({err})") from None
        return validate(data, str(path))
    with open(path) as f:
        header = tuple(h.strip() for h in f.readline().split(","))
    if "timestamp" in header:
        return read_rtde_recording(path, list(header))
    if header != COLUMNS:
        raise LogError(f"{path}: header is {','.join(header)!r}; expected {','.join(COLUMNS)} (or a ur_rtde recording with timestamp, target_q_*, actual_q_*, actual_qd_*)")
    try:
        data = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    except ValueError as err:
        raise LogError(f"{path}: {err}") from None
    return validate(data, str(path))


def write_log(path: Path, log: JointLog) -> Path:
    path = Path(path)
    with atomic_file(path, "w" if path.suffix == ".csv" else "wb") as f:
        if path.suffix == ".csv":
            f.write(",".join(COLUMNS) + "\n")
            np.savetxt(f, log.table(), delimiter=",", fmt="%.17g")
        else:
            np.savez(f, time=log.time, target=log.target, q=log.q, qd=log.qd)
    return path
