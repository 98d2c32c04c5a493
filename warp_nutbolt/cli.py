"""`warp-nutbolt` command line: demo and bench.

Misuse (bad flags or values) exits with status 2 and a message that names the problem and the
fix; a physics failure (buffer overflow) exits with status 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from warp_nutbolt.config import THREAD_MODELS, ConfigError, SimConfig


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; give a whole number such as 4") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def _device(text: str) -> str:
    if text == "cpu" or text == "cuda" or (text.startswith("cuda:") and text[5:].isdigit()):
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not a device; use cpu, cuda or cuda:N")


def _common(p: argparse.ArgumentParser, worlds: int) -> None:
    p.add_argument("--device", type=_device, default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    p.add_argument("--worlds", type=_positive_int, default=worlds, help=f"number of batched worlds (default {worlds})")
    p.add_argument("--thread", choices=THREAD_MODELS, default="helix", help="thread model (default helix; sdf needs CUDA)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warp-nutbolt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser("demo", help="scripted grasp / turn / release / re-grasp unscrewing; last line is JSON")
    _common(demo, worlds=4)
    demo.add_argument("--grasps", type=_positive_int, default=3, help="grasp cycles of half a turn each (default 3)")

    bench = sub.add_parser("bench", help="time the full scene; prints and writes JSON")
    _common(bench, worlds=4)
    bench.add_argument("--steps", type=_positive_int, default=20, help="timed policy steps (default 20)")
    bench.add_argument("--warmup", type=_positive_int, default=2, help="untimed policy steps first (default 2)")
    bench.add_argument("--no-graph", action="store_true", help="launch kernels eagerly instead of replaying a captured graph")
    bench.add_argument("--physics-only", action="store_true", help="skip the env.step loop (controller, observation, reward, resets)")
    bench.add_argument("--out", type=Path, default=None, help="JSON file to write (default benchmarks/results/bench-<device>-<thread>-<worlds>.json)")
    return parser


def _config(args) -> SimConfig:
    graph = not getattr(args, "no_graph", False)
    return SimConfig(worlds=args.worlds, device=args.device, thread=args.thread, graph_capture=graph)


def _check_device(parser: argparse.ArgumentParser, device: str) -> None:
    import warp as wp

    if device.startswith("cuda") and not wp.is_cuda_available():
        parser.error(f"--device {device}: no CUDA device is available here; use --device cpu")


def cmd_demo(args) -> dict:
    from warp_nutbolt.demo import DemoPlan, ScriptedUnscrew
    from warp_nutbolt.simulator import Simulator

    sim = Simulator(_config(args))
    return ScriptedUnscrew(sim, DemoPlan(grasps=args.grasps)).run()


def cmd_bench(args) -> dict:
    from warp_nutbolt.bench import run_bench, write_json_atomic

    result = run_bench(_config(args), steps=args.steps, warmup=args.warmup, env=not args.physics_only)
    out = args.out or Path("benchmarks/results") / f"bench-{args.device.replace(':', '')}-{args.thread}-{args.worlds}.json"
    write_json_atomic(out, result)
    result["written_to"] = str(out)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _config(args)  # validate before anything heavy
    except ConfigError as err:
        parser.error(str(err))
    _check_device(parser, args.device)
    from warp_nutbolt.simulator import CapacityOverflow

    try:
        result = {"demo": cmd_demo, "bench": cmd_bench}[args.command](args)
    except CapacityOverflow as err:
        print(f"warp-nutbolt: {err}", file=sys.stderr)
        return 1
    print(json.dumps(result))
    return 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
