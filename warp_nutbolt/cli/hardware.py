"""The real-arm path: `export-trajectory`, `check-trajectory`, `play-ur` and `replay-trajectory`."""

from __future__ import annotations

import sys
from pathlib import Path

from warp_nutbolt.cli.arguments import _device
from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.hardware.export import DEFAULT_LOOKAHEAD
from warp_nutbolt.hardware.limits import add_motion_limit_arguments


def add_parsers(sub) -> None:
    ex = sub.add_parser("export-trajectory", help="clip and up-sample one trial's targets for a real UR5e (CSV + JSON)")
    ex.add_argument("episode", type=Path)
    ex.add_argument("out", type=Path, help="CSV to write; the JSON sidecar goes beside it")
    ex.add_argument("--trial", type=int, default=0)
    ex.add_argument("--rate", type=float, default=480.0, help="output rate [Hz] (480 as in the paper; 500 for e-Series servoJ; an episode recorded with the jerk-limited command profile exports at its physics rate)")
    add_motion_limit_arguments(ex)
    ex.add_argument("--lookahead", type=int, default=DEFAULT_LOOKAHEAD, help=f"20 Hz waypoints the plan aims beyond the one due (default {DEFAULT_LOOKAHEAD}; 0: pass each waypoint moving, the former plan)")
    ck = sub.add_parser("check-trajectory", help="check an exported trajectory; exits 1 naming the first violation")
    ck.add_argument("file", type=Path)
    pu = sub.add_parser("play-ur", help="stream a trajectory to a UR controller with ur_rtde servoJ (dry run unless --execute)")
    pu.add_argument("file", type=Path)
    pu.add_argument("--host", required=True, help="the robot's IP address")
    pu.add_argument("--execute", action="store_true", help="really move the robot")
    pu.add_argument("--record", type=Path, default=None, help="record the joint log with ur_rtde while playing (CSV for `sysid --data`)")
    rp = sub.add_parser("replay-trajectory", help="drive the simulated UR5e open-loop with a trajectory file")
    rp.add_argument("files", type=Path, nargs="+", metavar="file", help="one or more exported trajectories, replayed together, one world each")
    rp.add_argument("--device", type=_device, default="cpu")


def cmd_hardware(args) -> dict:
    from warp_nutbolt.hardware.check import check_trajectory
    from warp_nutbolt.hardware.export import export_trajectory
    from warp_nutbolt.hardware.limits import motion_limits_from_arguments
    from warp_nutbolt.hardware.play_ur import load_checked, play_ur
    from warp_nutbolt.hardware.replay import replay_trajectories

    if args.command == "export-trajectory":
        limits = motion_limits_from_arguments(args)
        path, result = export_trajectory(args.episode, args.out, trial=args.trial, rate=args.rate, limits=limits, lookahead=args.lookahead)
        return {"written_to": str(path), "samples": result.samples, "rate_hz": args.rate, "peaks": result.peaks}
    if args.command == "check-trajectory":
        data, rate, limits = load_checked(args.file)  # raises TrajectoryError on the first violation
        return {
            "file": str(args.file),
            "ok": True,
            "samples": len(data),
            "rate_hz": rate,
            "peaks": check_trajectory(data, rate, limits).peaks,
        }
    if args.command == "play-ur":
        return play_ur(args.file, args.host, execute=args.execute, out=lambda line: print(line, file=sys.stderr), record=args.record)
    reports = replay_trajectories(args.files, device=args.device)
    if len(reports) == 1:
        return reports[0]
    return {
        "files": len(reports),
        "nut_separated": sum(r["nut_separated"] for r in reports),
        "nut_within_target_band": sum(r["nut_within_target_band"] for r in reports),
        "per_file": reports,
    }


def _check(args) -> str:
    paths = [args.episode] if args.command == "export-trajectory" else getattr(args, "files", None) or [args.file]
    for path in paths:
        if not path.is_file():
            raise ConfigError(f"{path}: no such file")
    if args.command == "export-trajectory":
        if args.rate <= 0 or min(args.velocity, args.acceleration, args.jerk, args.clip_per_step) <= 0:
            raise ConfigError("--rate, --velocity, --acceleration, --jerk and --clip-per-step must be positive")
        if args.lookahead < 0:
            raise ConfigError(f"--lookahead {args.lookahead} is negative; give 0 or more waypoints")
        from warp_nutbolt.hardware.limits import UR5E

        for flag in ("velocity", "acceleration", "jerk", "clip_per_step"):
            if getattr(args, flag) > getattr(UR5E, flag):
                raise ConfigError(
                    f"--{flag.replace('_', '-')} {getattr(args, flag):g} exceeds the UR5e's own {getattr(UR5E, flag):.4g} "
                    "(hardware/limits.py UR5E); give at most that"
                )
    return getattr(args, "device", "cpu")


COMMANDS = {name: Command(_check, cmd_hardware) for name in ("export-trajectory", "check-trajectory", "play-ur", "replay-trajectory")}
