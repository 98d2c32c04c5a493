"""`demo` and `bench`: the scripted demo and the throughput benchmark of the scene."""

from __future__ import annotations

from pathlib import Path

from warp_nutbolt.cli.arguments import _common, _config, _positive_int, _scene_settings, _settings_record
from warp_nutbolt.cli.command import Command


def add_parsers(sub) -> None:
    demo = sub.add_parser("demo", help="scripted grasp / turn / release / re-grasp unscrewing; last line is JSON")
    _common(demo, worlds=4)
    demo.add_argument("--grasps", type=_positive_int, default=3, help="grasp cycles of half a turn each (default 3)")
    _scene_settings(demo)

    bench = sub.add_parser("bench", help="time the full scene; prints and writes JSON")
    _common(bench, worlds=4)
    bench.add_argument("--steps", type=_positive_int, default=20, help="timed policy steps (default 20)")
    bench.add_argument("--warmup", type=_positive_int, default=2, help="untimed policy steps first (default 2)")
    bench.add_argument("--no-graph", action="store_true", help="launch kernels eagerly instead of replaying a captured graph")
    bench.add_argument(
        "--physics-only", action="store_true", help="skip the env.step loop (controller, observation, reward, resets)"
    )
    bench.add_argument(
        "--out",
        type=Path,
        default=None,
        help="JSON file to write (default runs/bench-<device>-<thread>-<worlds>.json; committed records live in benchmarks/results/)",
    )
    _scene_settings(bench)


def cmd_demo(args) -> dict:
    from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew
    from warp_nutbolt.sim.simulator import Simulator

    sim = Simulator(_config(args))
    return ScriptedUnscrew(sim, DemoPlan(grasps=args.grasps)).run() | {"settings": _settings_record(args)}


def cmd_bench(args) -> dict:
    from warp_nutbolt.io.atomic_write import write_json_atomic
    from warp_nutbolt.sim.bench import run_bench

    result = run_bench(_config(args), steps=args.steps, warmup=args.warmup, env=not args.physics_only)
    result["settings"] = _settings_record(args)
    # runs/, not benchmarks/results/: a plain `bench` must not overwrite the committed records.
    out = args.out or Path("runs") / f"bench-{args.device.replace(':', '')}-{args.thread}-{args.worlds}.json"
    write_json_atomic(out, result)
    result["written_to"] = str(out)
    return result


def _check(args) -> str:
    _config(args)  # validate before anything heavy
    return args.device


COMMANDS = {"demo": Command(_check, cmd_demo), "bench": Command(_check, cmd_bench)}
