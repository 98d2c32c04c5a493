"""`warp-nutbolt table1`: the paper's experiment as one command. It trains every time-limit variant
at every training seed the same way, evaluates each policy on one block of held-out trials, and
writes each seed's table and the paired comparison (exact McNemar pooled over seeds, Holm over the
variants' pairs).

Run again with the same flags, it goes on where it stopped: a finished run (its latest checkpoint
at the config's iterations) is not trained again, an unfinished one is resumed from its checkpoint, and
an evaluation with its eval.json is kept. Each run is an ordinary `train` folder
(DIR/seed-S/VARIANT) with its evaluation in DIR/seed-S/VARIANT/eval.

Held-out means held out from the worlds: a training run seeded s simulates worlds seeded s to
s + worlds - 1, and trial i of the evaluation is a world seeded eval_seed + i, so the command
refuses training seeds whose worlds meet the trials' seeds or each other's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from warp_nutbolt.cli.arguments import _device, _positive_int
from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.config.train import PRESETS
from warp_nutbolt.io.atomic_write import write_text_atomic

VARIANT_ORDER = ("rt-ir", "rt-i", "rt-r", "ppo", "peb")
STUDY_FILE = "study.json"
# What makes two invocations the same study (the device may change between them).
FIXED = ("preset", "worlds", "iterations", "settings", "eval_trials", "eval_seed")


def add_parsers(sub) -> None:
    p = sub.add_parser("table1", help="train the five time-limit variants at several seeds, evaluate each, table and pair them")
    p.add_argument("--out", type=Path, required=True, help="the study's folder; run the same command again to go on")
    p.add_argument("--preset", choices=sorted(PRESETS), default="scratch", help="how every run trains (default scratch)")
    p.add_argument("--variants", nargs="+", choices=VARIANT_ORDER, default=list(VARIANT_ORDER), help="default: all five")
    p.add_argument("--seeds", nargs="+", type=int, default=[610000, 620000, 630000],
                   help="training seeds, spaced by at least --worlds (default 610000 620000 630000)")  # fmt: skip
    p.add_argument("--device", type=_device, default="cpu", help="cpu, cuda or cuda:N, for training and evaluation")
    p.add_argument("--worlds", type=_positive_int, default=None, help="worlds per run (default: the preset's)")
    p.add_argument("--iterations", type=_positive_int, default=None, help="PPO iterations per run (default: the preset's)")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE", help="as train --set, for every run")
    p.add_argument("--eval-trials", type=_positive_int, default=100, help="held-out trials per policy (default 100)")
    p.add_argument("--eval-seed", type=int, default=5600000, help="first trial's seed (default 5600000)")
    p.add_argument("--no-progress", action="store_true", help="no per-iteration progress lines")


def check_seeds(seeds: list[int], worlds: int, eval_seed: int, eval_trials: int) -> None:
    """ConfigError unless every training seed's worlds miss the trials' seeds and each other's."""
    if len(set(seeds)) < len(seeds):
        raise ConfigError(f"--seeds {' '.join(map(str, seeds))} repeats a seed: give each training seed once")
    spans = sorted((s, s + worlds) for s in seeds)
    for (a, a_end), (b, _) in zip(spans, spans[1:]):
        if b < a_end:
            raise ConfigError(f"training seeds {a} and {b} share worlds' seeds ({worlds} worlds each): space --seeds by at least --worlds")
    for s, end in spans:
        if s < eval_seed + eval_trials and eval_seed < end:
            raise ConfigError(
                f"training seed {s} simulates worlds seeded {s}-{end - 1}, which meets the trials' seeds "
                f"{eval_seed}-{eval_seed + eval_trials - 1}: choose --seeds or --eval-seed apart"
            )


def _check(args) -> str:
    # The first run's `train`, checked as `train` checks it: a mistyped --set or a flag the preset
    # refuses fails here, before anything trains, and its resolved config (preset, then flags)
    # gives the study's worlds and iterations.
    cfg = _check_train(_train_argv(args, args.out / "seed-check" / args.variants[0], args.variants[0], args.seeds[0], args.worlds, args.iterations))
    study = {
        "preset": args.preset, "worlds": cfg.worlds, "iterations": cfg.iterations, "settings": list(args.settings),
        "eval_trials": args.eval_trials, "eval_seed": args.eval_seed,
    }  # fmt: skip
    check_seeds(args.seeds, study["worlds"], args.eval_seed, args.eval_trials)
    saved = args.out / STUDY_FILE
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out {args.out} is a file: give a folder for the study")
    if saved.is_file():
        try:
            before = json.loads(saved.read_text())["arguments"]
        except (ValueError, KeyError) as err:
            raise ConfigError(f"{saved} is not a study's record ({err}): choose a new --out") from None
        changed = [k for k in FIXED if before.get(k) != study[k]]
        if changed:
            raise ConfigError(
                f"{args.out} is a study with other {', '.join(changed)} ({', '.join(f'{k}={before.get(k)!r}' for k in changed)}):"
                " repeat its flags to go on, or choose a new --out"
            )
    elif args.out.exists() and any(args.out.iterdir()):
        raise ConfigError(f"--out {args.out} already holds files that are not a study: choose a new --out")
    args.study = study
    return args.device


def _train_argv(args, run: Path, variant: str, seed: int, worlds: int | None, iterations: int | None) -> list[str]:
    """`train` for one run of the study; worlds and iterations left to the preset where None."""
    argv = ["train", "--out", str(run), "--preset", args.preset, "--variant", variant, "--seed", str(seed), "--device", args.device]
    for flag, value in (("--worlds", worlds), ("--iterations", iterations)):
        if value is not None:
            argv += [flag, str(value)]
    for setting in args.settings:
        argv += ["--set", setting]
    return argv


def _check_train(argv: list[str]):
    """The TrainConfig `train` would run for `argv`, after train's own checks."""
    args, command = _parse(argv)
    command.check(args)
    return args.train_config


def _finished_iterations(run: Path) -> int:
    """The iteration of the run's latest checkpoint, the one its evaluation plays (0 if none)."""
    from warp_nutbolt.io.checkpoint import load_checkpoint

    latest = run / "checkpoints" / "latest.pt"
    return int(load_checkpoint(latest)["iteration"]) if latest.is_file() else 0


def _parse(argv: list[str]):
    """`train ...` or `eval ...` parsed as the command line parses them (main.py is not imported:
    it imports this module)."""
    from warp_nutbolt.cli import evaluate, train

    parser = argparse.ArgumentParser(prog="warp-nutbolt")
    sub = parser.add_subparsers(dest="command", required=True)
    train.add_parsers(sub)
    evaluate.add_parsers(sub)
    args = parser.parse_args(argv)
    args.argv = argv
    return args, (train.COMMANDS | evaluate.COMMANDS)[args.command]


def _subcommand(argv: list[str]):
    """One command of the CLI, checked and run in this process as `main` would."""
    args, command = _parse(argv)
    command.check(args)
    return command.run(args)


def _train(args, run: Path, variant: str, seed: int) -> tuple[str, int]:
    """Train the run to the study's iterations if it is not there yet: (what was done, the
    iteration its latest checkpoint is at)."""
    from warp_nutbolt.cli.train import TrainingInterrupted

    if (run / "config.json").is_file():
        done = _finished_iterations(run)
        if done >= json.loads((run / "config.json").read_text())["iterations"]:
            return "trained before", done
        argv = ["train", "--resume", str(run)]
    else:
        argv = _train_argv(args, run, variant, seed, args.study["worlds"], args.study["iterations"])
    if args.no_progress:
        argv.append("--no-progress")
    print(f"warp-nutbolt: table1: {' '.join(argv)}", file=sys.stderr)
    try:
        summary = _subcommand(argv)
    except TrainingInterrupted as err:
        raise TrainingInterrupted(f"{err}; or run the same `warp-nutbolt table1 --out {args.out} ...` again to go on with the study") from None
    return "trained", summary["iteration"]  # a run that ends uninterrupted checkpoints its last iteration


def _evaluate(args, run: Path) -> dict:
    out = run / "eval"
    if not (out / "eval.json").is_file():
        argv = ["eval", "--checkpoint", str(run / "checkpoints" / "latest.pt"), "--trials", str(args.study["eval_trials"]),
                "--seed", str(args.study["eval_seed"]), "--device", args.device, "--out", str(out)]  # fmt: skip
        print(f"warp-nutbolt: table1: {' '.join(argv)}", file=sys.stderr)
        _subcommand(argv)
    return json.loads((out / "eval.json").read_text())


def _run(args) -> dict:
    from warp_nutbolt.analysis.paired_success import check_same_trials, compare, markdown, read_trials
    from warp_nutbolt.evaluation.report import table

    args.out.mkdir(parents=True, exist_ok=True)
    record = {"arguments": args.study, "runs": {}}
    saved = args.out / STUDY_FILE
    if saved.is_file():
        record["runs"] = json.loads(saved.read_text())["runs"]
    for seed in args.seeds:
        for variant in [v for v in VARIANT_ORDER if v in args.variants]:
            run = args.out / f"seed-{seed}" / variant
            status, iterations = _train(args, run, variant, seed)
            result = _evaluate(args, run)
            record["runs"][f"seed-{seed}/{variant}"] = {
                "seed": seed, "variant": variant, "status": status, "iterations": iterations,
                "success_rate": result["success_rate"], "success_rate_wilson95": result["success_rate_wilson95"],
                "separation_time_s": result["separation_time_s"], "lineage": result.get("lineage"),
            }  # fmt: skip
            write_text_atomic(saved, json.dumps(record, indent=1) + "\n")
    # The tables and the pairing cover every run of the study, also those of earlier calls
    # with other --seeds or --variants.
    runs = sorted(record["runs"].values(), key=lambda r: (r["seed"], VARIANT_ORDER.index(r["variant"])))
    for seed in sorted({r["seed"] for r in runs}):
        table([args.out / f"seed-{seed}" / r["variant"] / "eval" for r in runs if r["seed"] == seed], args.out / f"seed-{seed}" / "table.md")
    cells = {(r["variant"], r["seed"]): read_trials(args.out / f"seed-{r['seed']}" / r["variant"] / "eval") for r in runs}
    check_same_trials(cells)
    summary = compare(cells, [v for v in VARIANT_ORDER if any(r["variant"] == v for r in runs)])
    (args.out / "paired").mkdir(exist_ok=True)
    write_text_atomic(args.out / "paired" / "paired.json", json.dumps(summary, indent=1) + "\n")
    write_text_atomic(args.out / "paired" / "paired.md", markdown(summary))
    return {"out": str(args.out), "runs": {k: r["success_rate"] for k, r in record["runs"].items()}, "paired": str(args.out / "paired" / "paired.md")}


COMMANDS = {"table1": Command(_check, _run)}
