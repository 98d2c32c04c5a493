"""`warp-nutbolt` command line: simulate, train, evaluate, view and export the nut-unscrewing task.

Misuse (bad flags or values) exits with status 2 and a message that names the problem and the
fix; a physics failure (buffer overflow) exits with status 1.

Each command group is a module of this package with `add_parsers(sub)` and `COMMANDS` (name to
Command: what it checks before anything heavy, what it runs); `main` looks the command up there.
"""

from __future__ import annotations

import argparse
import json
import sys

from warp_nutbolt.cli import episodes, evaluate, hardware, simulate, table1, train
from warp_nutbolt.cli.arguments import _check_device, _device, _positive_int
from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.sysid.commands import SYSID_COMMANDS, add_sysid_parsers, check_sysid_args

GROUPS = (simulate, train, evaluate, hardware, episodes, table1)


def _check_sysid(args) -> str:
    check_sysid_args(args)
    return args.device


def _run_sysid(args) -> dict:
    from warp_nutbolt.sysid.commands import run_sysid_command

    return run_sysid_command(args)


COMMANDS: dict[str, Command] = {name: cmd for group in GROUPS for name, cmd in group.COMMANDS.items()}
COMMANDS |= {name: Command(_check_sysid, _run_sysid) for name in SYSID_COMMANDS}


class ReasonFirstParser(argparse.ArgumentParser):
    """Misuse prints one line, the reason, and where the usage is (argparse's default puts the
    whole usage first); the sub-command parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = ReasonFirstParser(prog="warp-nutbolt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS[:3]:
        group.add_parsers(sub)
    add_sysid_parsers(sub, _positive_int, _device)
    for group in GROUPS[3:]:
        group.add_parsers(sub)
    for command in sub.choices.values():
        command.add_argument("--verbose", action="store_true", help="show Warp's own messages (its banner and every kernel module load)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = argv
    import warp as wp

    # Warp logs a banner and ~70 module-load lines at INFO; warnings and errors still show.
    wp.config.log_level = wp.LOG_INFO if args.verbose else wp.LOG_WARNING
    command = COMMANDS[args.command]
    try:
        device = command.check(args)
    except ConfigError as err:
        _misuse(err)
    _check_device(parser, device)
    from warp_nutbolt.cli.train import TrainingInterrupted
    from warp_nutbolt.evaluation.recorder import IncompatibleCheckpoint
    from warp_nutbolt.hardware.check import TrajectoryError, TrajectoryFileError
    from warp_nutbolt.io.checkpoint import CheckpointError
    from warp_nutbolt.io.episode_file import EpisodeFileError
    from warp_nutbolt.io.run_lock import RunLocked
    from warp_nutbolt.sim.simulator import CapacityOverflow
    from warp_nutbolt.sysid.log import LogError
    from warp_nutbolt.viewer.render_clip import ClipError

    try:
        result = command.run(args)
    except (ConfigError, IncompatibleCheckpoint, CheckpointError, RunLocked, TrajectoryFileError, EpisodeFileError, LogError, ClipError) as err:
        _misuse(err)  # bad input, exit 2
    except (CapacityOverflow, TrajectoryError) as err:  # the input was read and fails its check
        print(f"warp-nutbolt: {err}", file=sys.stderr)
        return 1
    except TrainingInterrupted as err:
        print(f"warp-nutbolt: {err}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("warp-nutbolt: interrupted", file=sys.stderr)
        return 130
    if isinstance(result, int):  # a relaunch under torchrun: its exit status
        return result
    print(json.dumps(_finite(result), allow_nan=False))
    return 0


def _finite(value):
    """`value` with every NaN or infinity as null: the printed line must be valid JSON."""
    import math

    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _misuse(err: Exception) -> None:
    """Bad input: one line naming the problem and its fix, then exit status 2, as argparse's own
    errors do (SystemExit, so main() behaves alike for both)."""
    print(f"warp-nutbolt: error: {err}", file=sys.stderr)
    raise SystemExit(2) from None


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
