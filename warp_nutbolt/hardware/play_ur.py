"""Stream a checked trajectory to a UR controller with ur_rtde's servoJ (an optional extra).

Without `execute` nothing moves: we print what would be sent. With it: the file is checked
first, the arm moves to the first point slowly with moveJ, then every row goes out with servoJ at
the file's rate, one control period each (initPeriod / waitPeriod), and the robot is stopped
(servoStop, stopScript) at the end, on Ctrl-C and on any error. The gripper column is not sent:
a Hand-E is driven through its own URCap, not through servoJ. No real robot has been driven with
this code by its authors; it is tested against a stand-in for `RTDEControlInterface`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from warp_nutbolt.hardware.check import TrajectoryError, TrajectoryFileError, check_trajectory, read_trajectory_csv
from warp_nutbolt.hardware.limits import MotionLimits, bounded
from warp_nutbolt.hardware.sidecar import sidecar_path

APPROACH_SPEED = 0.2
"""moveJ speed to the first point [rad/s]: slow, so a person can stop it."""
APPROACH_ACCELERATION = 0.3
"""[rad/s^2]"""
LOOKAHEAD_S = 0.1
GAIN = 300


def load_checked(path: Path) -> tuple:
    """(samples, rate, limits) of a trajectory that passes its check, else TrajectoryError. The
    limits are the sidecar's, held within the UR5e's own (hardware.limits.bounded)."""
    data = read_trajectory_csv(path)
    meta_path = sidecar_path(path)
    try:
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        rate = float(meta.get("rate_hz", round(1.0 / (data[1, 0] - data[0, 0]))))
        limits = MotionLimits(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["limits"].items()}) if "limits" in meta else MotionLimits()
    except (ValueError, TypeError, ZeroDivisionError) as err:
        raise TrajectoryFileError(f"{meta_path}: not a trajectory sidecar ({err}); export the trajectory again") from None
    if not (rate > 0 and math.isfinite(rate)):
        raise TrajectoryFileError(f"{meta_path}: rate_hz {rate} is not a positive rate; export the trajectory again")
    limits = bounded(limits)
    result = check_trajectory(data, rate, limits)
    if not result.ok:
        raise TrajectoryError(f"{path} fails its check: {result.violations[0]}")
    return data, rate, limits


RECORDED_VARIABLES = ["timestamp", "target_q", "actual_q", "actual_qd"]
"""What `--record` asks ur_rtde to write: the columns `sysid --data` reads."""


def play_ur(path: Path, host: str, execute: bool = False, rtde_factory=None, out=print, record: Path | None = None, receive_factory=None) -> dict:
    """Returns a summary; `rtde_factory(host)` builds the control interface and
    `receive_factory(host)` the receive interface for `record` (ur_rtde's by default). With
    `record`, ur_rtde's own recorder writes the joint log from the first servoJ to the stop."""
    data, rate, limits = load_checked(path)
    dt = 1.0 / rate
    first = data[0, 1:7].tolist()
    if not execute:
        out(f"dry run: would moveJ to {first} at {APPROACH_SPEED} rad/s, then servoJ {len(data)} points at {rate:g} Hz "
            f"({data[-1, 0]:.2f} s) to {host}; pass --execute to move the robot")  # fmt: skip
        for row in data[:: max(1, len(data) // 10)]:
            out("  t=%.4f q=[%s]" % (row[0], ", ".join(f"{x:.4f}" for x in row[1:7])))
        if record is not None:
            out(f"  and record {', '.join(RECORDED_VARIABLES)} to {record} with ur_rtde's startFileRecording (then: warp-nutbolt sysid --data {record})")
        return {"executed": False, "points": len(data), "rate_hz": rate}
    if rtde_factory is None:
        try:
            from rtde_control import RTDEControlInterface
        except ImportError:
            raise TrajectoryError("--execute needs ur_rtde: pip install 'warp-nutbolt[ur]'") from None
        rtde_factory = RTDEControlInterface
    receiver = None
    if record is not None and receive_factory is None:
        try:
            from rtde_receive import RTDEReceiveInterface
        except ImportError:
            raise TrajectoryError("--record needs ur_rtde: pip install 'warp-nutbolt[ur]'") from None
        receive_factory = RTDEReceiveInterface
    rtde = rtde_factory(host)
    sent = 0
    try:
        rtde.moveJ(first, APPROACH_SPEED, APPROACH_ACCELERATION)
        if record is not None:
            receiver = receive_factory(host)
            receiver.startFileRecording(str(record), RECORDED_VARIABLES)
        for row in data:
            start = rtde.initPeriod()
            rtde.servoJ(row[1:7].tolist(), limits.velocity, limits.acceleration, dt, LOOKAHEAD_S, GAIN)
            rtde.waitPeriod(start)
            sent += 1
    finally:
        # Ctrl-C, an error or the end: stop servoing and the control script either way.
        rtde.servoStop()
        rtde.stopScript()
        if receiver is not None:
            receiver.stopFileRecording()
    return {"executed": True, "points": sent, "rate_hz": rate} | ({"recorded_to": str(record)} if record is not None else {})
