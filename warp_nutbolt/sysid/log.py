"""Joint logs for system identification.

A log is a `.csv` with the header below, or an `.npz` with arrays `time` [T], `target` [T, 6],
`q` [T, 6] and `qd` [T, 6]: time [s] (strictly increasing, constant step), the commanded joint
targets [rad] (a UR5e RTDE recording's `target_q`), and the measured joint positions [rad] and
velocities [rad/s] (`actual_q`, `actual_qd`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_nutbolt.atomic_write import atomic_file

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
    if header != COLUMNS:
        raise LogError(f"{path}: header is {','.join(header)!r}; expected {','.join(COLUMNS)}")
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
