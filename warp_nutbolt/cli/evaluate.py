"""`eval`, `table` and `record`: seeded trials of a policy or of the scripted expert, Table I
side by side with the paper's, and episode files."""

from __future__ import annotations

import sys
from pathlib import Path

from warp_nutbolt.cli.arguments import _device, _expert_env_settings, _nonnegative_float, _positive_int, _setting
from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import THREAD_MODELS, ConfigError, SimConfig


def add_parsers(sub) -> None:
    record = sub.add_parser("record", help="record episodes of a checkpoint's policy or of the scripted demo to an episode file")
    source = record.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a training checkpoint (DIR/checkpoints/best.pt or latest.pt)")
    source.add_argument("--scripted", action="store_true", help="the scripted grasp / turn / re-grasp demo")
    source.add_argument("--expert", action="store_true", help="the scripted expert, through the policy's action interface")
    record.add_argument("--out", type=Path, required=True, help="episode file to write (.npz)")
    record.add_argument("--trials", type=_positive_int, default=1, help="trials (one world each; trial i is seeded seed + i)")
    record.add_argument("--seed", type=int, default=0)
    record.add_argument("--device", type=_device, default="cpu")
    record.add_argument("--steps", type=_positive_int, default=None, help="policy steps (default: the episode length)")
    record.add_argument("--grasps", type=_positive_int, default=3, help="scripted grasp cycles (default 3)")

    ev = sub.add_parser(
        "eval", help="run seeded trials of a checkpoint; writes eval.json, table.md, plots, per-step data, episodes"
    )
    ev_source = ev.add_mutually_exclusive_group(required=True)
    ev_source.add_argument("--checkpoint", type=Path, help="a training checkpoint (DIR/checkpoints/latest.pt)")
    ev_source.add_argument("--expert", action="store_true", help="the scripted expert (warp_nutbolt/experts/unscrew_expert.py) instead of a policy")
    ev.add_argument(
        "--trials", type=_positive_int, default=10, help="trials (default 10, as in the paper); trial i uses seed + i"
    )
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--out", type=Path, required=True)
    ev.add_argument("--device", type=_device, default="cpu")
    ev.add_argument("--steps", type=_positive_int, default=None, help="policy steps per trial (default: the episode length)")
    ev.add_argument(
        "--thread", choices=THREAD_MODELS, default=None,
        help="thread model to evaluate on (default: the one the checkpoint trained on; sdf needs CUDA): a policy's transfer",
    )  # fmt: skip
    ev.add_argument(
        "--episode-length",
        type=_positive_int,
        default=None,
        help="evaluate at this time limit [policy steps] instead of the trained one",
    )
    ev.add_argument(
        "--start-turns",
        type=_nonnegative_float,
        default=None,
        help="start each trial from one of the scripted expert's own states with at most this many turns to "
        "separation (the training curriculum's 'expert' source) instead of the paper's start: where along the task "
        "a policy fails; not a Table I result",
    )
    ev.add_argument(
        "--set", dest="settings", action="append", type=_setting, default=[], metavar="KEY=VALUE",
        help="with --expert: set an env config field as train's --set does (e.g. physics_dt=0.0020833333333333333, "
        "substeps=24, sdf.triangle_pairs_per_world=131072); repeatable",
    )  # fmt: skip
    tb = sub.add_parser("table", help="put several evaluations side by side with the paper's Table I")
    tb.add_argument("dirs", type=Path, nargs="+")
    tb.add_argument("--out", type=Path, required=True)


def eval_progress(lines: int = 10):
    """A `progress(step, steps)` for `eval` that prints about `lines` lines to stderr, so that a
    long evaluation (minutes on a CPU, or on the sdf thread) shows how far a cut one got."""
    import time

    start = time.perf_counter()

    def report(step: int, steps: int) -> None:
        if step == steps or step % max(1, -(-steps // lines)) == 0:
            print(f"warp-nutbolt: eval step {step}/{steps}, {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)

    return report


def cmd_record(args) -> dict:
    from warp_nutbolt.evaluation.recorder import record_expert, record_policy, record_scripted

    if args.scripted:
        path = record_scripted(args.out, worlds=args.trials, grasps=args.grasps, device=args.device)
    elif args.expert:
        path = record_expert(args.out, trials=args.trials, seed=args.seed, device=args.device, steps=args.steps)
    else:
        path = record_policy(args.checkpoint, args.out, trials=args.trials, seed=args.seed, device=args.device, steps=args.steps)
    return {"written_to": str(path)}


def _check_eval(args) -> str:
    args.env_settings = _expert_env_settings(args)
    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise ConfigError(f"--checkpoint {args.checkpoint}: no such file; pass DIR/checkpoints/best.pt of a training run")
    if args.thread is not None:
        from warp_nutbolt.config.sim import validate

        validate(SimConfig(device=args.device, thread=args.thread))  # sdf on the CPU: say so before loading anything
    return args.device


def _run_eval(args) -> dict:
    from warp_nutbolt.evaluation.report import evaluate

    r = evaluate(
        args.checkpoint,
        args.out,
        trials=args.trials,
        seed=args.seed,
        device=args.device,
        steps=args.steps,
        episode_length=args.episode_length,
        expert=args.expert,
        start_turns=args.start_turns,
        thread=args.thread,
        env_settings=args.env_settings,
        progress=eval_progress(),
    )
    # "start" only where trials have a start state to name (not the point-mass task).
    keys = ("variant", "start", "trials", "success_rate", "success_rate_wilson95", "separation_time_s", "phase")
    return {k: r[k] for k in keys if k in r} | {"out": str(args.out)}


def _check_table(args) -> str:
    missing = [str(d) for d in args.dirs if not (d / "eval.json").is_file()]
    if missing:
        raise ConfigError(f"no eval.json in {', '.join(missing)}; run `warp-nutbolt eval --out DIR` first")
    return "cpu"


def _run_table(args) -> dict:
    from warp_nutbolt.evaluation.report import table

    table(args.dirs, args.out)
    return {"written_to": str(args.out)}


def _check_record(args) -> str:
    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise ConfigError(f"--checkpoint {args.checkpoint}: no such file; pass DIR/checkpoints/best.pt of a training run")
    return args.device


COMMANDS = {
    "eval": Command(_check_eval, _run_eval),
    "table": Command(_check_table, _run_table),
    "record": Command(_check_record, cmd_record),
}
