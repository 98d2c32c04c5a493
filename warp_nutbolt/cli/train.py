"""`train`: PPO (ours or skrl's), imitation of the expert, presets and resuming, on one device
or data-parallel over several GPUs through torchrun."""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

from warp_nutbolt.cli.arguments import (
    VARIANT_NAMES,
    _device,
    _non_negative_int,
    _nonnegative_float,
    _positive_int,
    _put_setting,
    _setting,
)
from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import THREAD_MODELS, ConfigError
from warp_nutbolt.config.train import PRESETS as TRAIN_PRESETS


def add_parsers(sub) -> None:
    train = sub.add_parser("train", help="train PPO on the task; writes config.json, metrics.jsonl, tb/ and checkpoints/")
    train.add_argument("--variant", choices=VARIANT_NAMES, default=None, help="time-limit variant (default rt-ir)")
    train.add_argument("--device", type=_device, default=None, help="cpu, cuda or cuda:N (default cpu)")
    train.add_argument("--worlds", type=_positive_int, default=None, help="batched worlds (default 4)")
    train.add_argument("--thread", choices=THREAD_MODELS, default=None, help="thread model (default helix)")
    train.add_argument(
        "--iterations", type=_non_negative_int, default=None, help="total PPO iterations (default 10; 0 only with --dagger: the imitated policy alone)"
    )
    train.add_argument("--seed", type=int, default=None, help="seed of the env, the networks and the sampling (default 0)")
    train.add_argument("--preset", choices=sorted(TRAIN_PRESETS), default=None, help="a named starting config; flags override it")
    train.add_argument("--task", choices=("nut", "point-mass"), default=None, help="nut (default) or the point-mass toy task")
    train.add_argument(
        "--learner", choices=("ours", "skrl"), default=None, help="ours (default) or skrl's PPO, the paper's learner (pip install -e '.[skrl]')"
    )
    train.add_argument(
        "--skrl-time-limits", choices=("ours", "skrl"), default="ours",
        help="with --learner skrl: end episodes at the limit as the variant says (ours, default) or pass the env's signals as they come (skrl)",
    )  # fmt: skip
    train.add_argument("--episode-length", type=_positive_int, default=None, help="policy steps per episode (default 700)")
    train.add_argument(
        "--episode-length-range",
        type=_positive_int,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="draw each episode's length from [LO, HI] policy steps",
    )
    train.add_argument(
        "--rollout-steps", type=_positive_int, default=None, help="policy steps per world per iteration (default 32)"
    )
    train.add_argument(
        "--set",
        dest="settings",
        action="append",
        type=_setting,
        default=[],
        metavar="KEY=VALUE",
        help="set an env config field, nested with dots, VALUE in JSON (e.g. reward.im_near_nut_only=true, substeps=6), "
        "or a PPO field as ppo.NAME (e.g. ppo.gamma=0.995); repeatable",
    )
    train.add_argument(
        "--init-from",
        type=Path,
        default=None,
        metavar="CHECKPOINT",
        help="start a new run from this checkpoint's actor, critic and normalisers (its optimiser, random streams and curriculum are the new run's own)",
    )
    train.add_argument(
        "--init-log-std",
        type=float,
        default=None,
        metavar="LOG_STD",
        help="with --init-from: start the policy's exploration at this log standard deviation (e.g. -4.6 for 0.01), not the checkpoint's",
    )
    train.add_argument(
        "--pretrain-expert",
        type=int,
        default=None,
        metavar="EPISODES",
        help="before PPO, clone the scripted expert's behaviour from this many of its episodes (learners/imitation/pretrain.py)",
    )
    train.add_argument(
        "--dagger",
        type=_positive_int,
        default=None,
        metavar="ROUNDS",
        help="before PPO, this many DAgger rounds from the paper's start: the actor learns the scripted expert's actions "
        "on the states its own actions reach (learners/imitation/dagger.py); its policy is checkpoints/latest.pt at iteration 0",
    )
    train.add_argument(
        "--dagger-worlds", type=_positive_int, default=None, metavar="N", help="worlds (700-step episodes) of each DAgger round (default 16)"
    )
    train.add_argument(
        "--dagger-expert",
        choices=("step", "smooth"),
        default=None,
        help="the expert DAgger imitates: step, its alignment over the nut a switch from hovering to descending "
        "(default), or smooth, descending as it aligns (expert.ExpertPlan.smooth_alignment)",
    )
    train.add_argument(
        "--dagger-noise",
        type=_nonnegative_float,
        default=None,
        metavar="SIGMA",
        help="Gaussian noise of this standard deviation on every action of the DAgger episodes, the labels the "
        "expert's clean actions (DART; default 0)",
    )
    train.add_argument(
        "--fit-steps",
        type=_positive_int,
        default=None,
        metavar="N",
        help="optimiser steps of each fit to the expert's labels, the cloning of --pretrain-expert or each DAgger round "
        "(pretrain_steps, default 2000): a fixed count, so more DAgger worlds pool more labels and get fewer passes over them",
    )
    train.add_argument(
        "--dagger-keep",
        choices=("best", "last"),
        default=None,
        help="the policy DAgger ends with: best, the actor whose own episodes (beta 0) succeeded most often (default), "
        "or last, the last round's fit",
    )
    train.add_argument(
        "--cuda-graph",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="on CUDA, replay each minibatch step as a CUDA graph (ppo.cuda_graph, default on; "
        "--no-cuda-graph runs it eagerly; see docs/performance.md)",
    )
    train.add_argument(
        "--stagger-episodes",
        action="store_true",
        default=None,
        help="start PPO's first episodes at random steps into their time limit, so that the worlds do not all reset "
        "together (each iteration's batch then spans the task's phases)",
    )
    train.add_argument(
        "--snapshot-every",
        type=_non_negative_int,
        default=None,
        metavar="N",
        help="also keep checkpoints/iteration-NNNNNN.pt every N PPO iterations, to evaluate the run at several budgets (default 0: none)",
    )
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.add_argument(
        "--gpus",
        type=_positive_int,
        default=None,
        help="data-parallel over G GPUs of this host (torchrun, NCCL); --worlds is per GPU",
    )
    where = train.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=Path, help="new run directory")
    where.add_argument(
        "--resume", type=Path, metavar="DIR", help="continue the run in DIR exactly (only --iterations may change)"
    )


def _train_config(args):
    """The run's TrainConfig: preset, then explicit flags; or the saved one when resuming."""
    import dataclasses

    from warp_nutbolt.config.train import TrainConfig

    flags = {k: getattr(args, k) for k in ("variant", "device", "worlds", "thread", "iterations", "seed", "task", "learner")}
    if args.resume is not None:
        given = [f"--{k.replace('_', '-')}" for k, v in flags.items() if v is not None and k != "iterations"]
        given += [
            f
            for f, v in (
                ("--preset", args.preset),
                ("--episode-length", args.episode_length),
                ("--episode-length-range", args.episode_length_range),
                ("--rollout-steps", args.rollout_steps),
                ("--set", args.settings or None),
                ("--pretrain-expert", args.pretrain_expert),
                ("--dagger", args.dagger),
                ("--dagger-worlds", args.dagger_worlds),
                ("--dagger-keep", args.dagger_keep),
                ("--dagger-expert", args.dagger_expert),
                ("--dagger-noise", args.dagger_noise),
                ("--fit-steps", args.fit_steps),
                ("--init-from", args.init_from),
                ("--init-log-std", args.init_log_std),
                ("--stagger-episodes", args.stagger_episodes),
                ("--snapshot-every", args.snapshot_every),
                ("--cuda-graph" if args.cuda_graph else "--no-cuda-graph", args.cuda_graph),
            )
            if v is not None
        ]
        if given:
            raise ConfigError(f"--resume continues the saved config; drop {', '.join(given)} (only --iterations may change)")
        path = args.resume / "config.json"
        if not path.exists():
            raise ConfigError(f"--resume {args.resume}: no config.json there; start a run with --out DIR first")
        cfg = TrainConfig.from_dict(json.loads(path.read_text()))
        if cfg.learner == "skrl":
            raise ConfigError(f"--resume {args.resume}: a run of skrl's PPO cannot be resumed; start a new one with --out")
        return dataclasses.replace(cfg, iterations=args.iterations) if args.iterations is not None else cfg
    _refuse_used_out(args.out)
    base = copy.deepcopy(TRAIN_PRESETS[args.preset]) if args.preset else {}
    base.update({k: v for k, v in flags.items() if v is not None})
    env = dict(base.pop("env_overrides", {}))
    if args.episode_length is not None:
        env["episode_length"] = args.episode_length
    if args.episode_length_range is not None:
        lo, hi = args.episode_length_range
        env["episode_length_range"] = (lo, hi)
        env.setdefault("episode_length", hi)
    ppo_settings = {}
    for path, value in args.settings:
        if path[0] == "ppo":
            if len(path) != 2:
                raise ConfigError(f"--set {'.'.join(path)}: PPO fields are flat (e.g. ppo.gamma=0.995)")
            ppo_settings[path[1]] = value
            continue
        _put_setting(env, path, value)
    for flag, value in (("--dagger-worlds", args.dagger_worlds), ("--dagger-keep", args.dagger_keep), ("--dagger-expert", args.dagger_expert), ("--dagger-noise", args.dagger_noise)):
        if value is not None and args.dagger is None:
            raise ConfigError(f"{flag} shapes the DAgger rounds; give --dagger ROUNDS too")
    keep_best = None if args.dagger_keep is None else args.dagger_keep == "best"
    smooth = None if args.dagger_expert is None else args.dagger_expert == "smooth"
    dagger_fields = (("dagger_rounds", args.dagger), ("dagger_worlds", args.dagger_worlds), ("dagger_keep_best", keep_best), ("dagger_smooth_expert", smooth), ("dagger_action_noise", args.dagger_noise))
    base.update({k: v for k, v in dagger_fields if v is not None})
    cfg = TrainConfig(env_overrides=env, **base)
    if args.rollout_steps is not None:
        cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, rollout_steps=args.rollout_steps))
    if args.cuda_graph is not None:
        cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, cuda_graph=args.cuda_graph))
    if args.pretrain_expert is not None:
        cfg = dataclasses.replace(cfg, pretrain_expert_episodes=args.pretrain_expert)
    if args.fit_steps is not None:
        if not (args.dagger or args.pretrain_expert):
            raise ConfigError("--fit-steps sets the steps of each fit to the expert; give --dagger ROUNDS or --pretrain-expert EPISODES too")
        cfg = dataclasses.replace(cfg, pretrain_steps=args.fit_steps)
    if args.stagger_episodes:
        cfg = dataclasses.replace(cfg, stagger_episodes=True)
    if args.snapshot_every is not None:
        cfg = dataclasses.replace(cfg, snapshot_every=args.snapshot_every)
    if args.init_from is not None:
        if not args.init_from.is_file():
            raise ConfigError(f"--init-from {args.init_from}: no such checkpoint; pass DIR/checkpoints/latest.pt of a training run")
        cfg = dataclasses.replace(cfg, init_from=str(args.init_from), init_from_log_std=args.init_log_std)
    elif args.init_log_std is not None:
        raise ConfigError("--init-log-std sets the exploration of a policy loaded by --init-from; give --init-from CHECKPOINT too")
    if ppo_settings:
        from warp_nutbolt.learners.ppo.config import PPOConfig

        fields = {f.name: f for f in dataclasses.fields(PPOConfig)}
        unknown = sorted(set(ppo_settings) - set(fields))
        if unknown:
            raise ConfigError(f"--set ppo.{unknown[0]}: no such PPO field; allowed: {', '.join('ppo.' + n for n in fields)}")
        cfg = TrainConfig.from_dict(cfg.to_dict() | {"ppo": dataclasses.asdict(cfg.ppo) | ppo_settings})
    if cfg.learner == "skrl":
        import importlib.util

        if importlib.util.find_spec("skrl") is None:
            raise ConfigError("--learner skrl needs skrl: pip install -e '.[skrl]'")
        if args.gpus is not None or cfg.pretrain_expert_episodes or cfg.dagger_rounds:
            raise ConfigError("--learner skrl runs one process without expert pre-training; drop --gpus / --pretrain-expert / --dagger")
    if args.gpus is not None and cfg.dagger_rounds:
        raise ConfigError("--dagger runs in one process; drop --gpus (train --dagger on one device, then --init-from its checkpoint under --gpus)")
    if cfg.task == "nut":
        from warp_nutbolt.tasks.make_env import env_configs

        env_configs(cfg.device, cfg.worlds, cfg.variant, cfg.thread, cfg.seed, **cfg.env_overrides)  # validate early
    return cfg


def relaunch_with_torchrun(gpus: int, argv: list[str]) -> int:
    """`train --gpus G`: the same command under torchrun, one process per GPU."""
    import os
    import subprocess

    rest, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == "--gpus":
            skip = True
            continue
        if not a.startswith("--gpus="):
            rest.append(a)
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc-per-node",
        str(gpus),
        "-m",
        "warp_nutbolt",
        *rest,
    ]
    print("warp-nutbolt: " + " ".join(cmd), file=sys.stderr)
    return subprocess.call(cmd, env=dict(os.environ))


class TrainingInterrupted(Exception):
    """Ctrl-C stopped `train` after an iteration; the message says where and how to go on."""


def cmd_train(args, cfg) -> dict:
    import contextlib
    import os
    import shutil

    from warp_nutbolt.io.run_lock import run_lock
    from warp_nutbolt.learners.ppo.run_summary import read_metrics, summarize
    from warp_nutbolt.learners.training import DAGGER_STATE, make_trainer

    out = args.resume if args.resume is not None else args.out
    # Under torchrun every rank writes into one directory; rank 0 holds it for all of them.
    lock = run_lock(out) if int(os.environ.get("RANK", "0")) == 0 else contextlib.nullcontext()
    with lock:
        resume = args.resume is not None
        if resume and not _has_checkpoint(out):
            # Killed before its first checkpoint: the saved config starts again. Cut during its
            # DAgger rounds, it continues them from their saved state (training.imitate_expert);
            # else there is nothing to continue.
            resume = False
            if not (out / DAGGER_STATE).is_file():
                print(f"warp-nutbolt: {out} has no checkpoint yet; restarting its saved config from iteration 0", file=sys.stderr)
                for name in ("metrics.jsonl", "pretrain.json", "dagger.json"):
                    (out / name).unlink(missing_ok=True)
                shutil.rmtree(out / "tb", ignore_errors=True)
        elif not resume:
            _refuse_used_out(out)  # another run may have begun here since the first check
        if not args.no_progress and not resume:
            print("warp-nutbolt: building the env (the first run on a machine compiles kernels: a few minutes)", file=sys.stderr)
        if cfg.learner == "skrl":
            from warp_nutbolt.learners.skrl import train_skrl

            train_skrl(cfg, out, progress=not args.no_progress, time_limits=args.skrl_time_limits)
            trainer = None
        else:
            trainer = make_trainer(cfg, out, resume=resume)
            if resume and trainer.iteration >= cfg.iterations:
                print(f"warp-nutbolt: {out} is already at iteration {trainer.iteration} of {cfg.iterations}; pass --iterations N to train further", file=sys.stderr)
            trainer.run(progress=not args.no_progress)
    learner = {"learner": "skrl"} if trainer is None else {}
    summary = {"out": str(out), **learner, **summarize(read_metrics(out / "metrics.jsonl"))}
    if trainer is not None and trainer.interrupted:
        raise TrainingInterrupted(
            f"interrupted after iteration {trainer.iteration}; checkpoint {out / 'checkpoints' / 'latest.pt'}; continue with --resume {out}"
        )
    return summary


def _has_checkpoint(run: Path) -> bool:
    from warp_nutbolt.io.checkpoint import previous_path

    latest = run / "checkpoints" / "latest.pt"
    return latest.is_file() or previous_path(latest).is_file()


def _refuse_used_out(run: Path) -> None:
    """ConfigError if `run` already holds a run's files (its lock file alone does not count)."""
    from warp_nutbolt.io.run_lock import LOCK_NAME

    if run.exists() and any(p.name != LOCK_NAME for p in run.iterdir()):
        raise ConfigError(f"--out {run} already holds files; pass --resume {run} to continue that run or choose a new --out")


def _check(args) -> str:
    args.train_config = cfg = _train_config(args)
    if args.gpus is not None:
        import os

        if "WORLD_SIZE" in os.environ:
            raise ConfigError("--gpus starts torchrun itself; under torchrun leave it out")
        if not cfg.device.startswith("cuda"):
            raise ConfigError(
                "--gpus needs --device cuda; for CPU processes run torchrun --nproc-per-node N -m warp_nutbolt train ..."
            )
    return cfg.device  # main() checks that CUDA is there before _run relaunches under torchrun


def _run(args):
    if args.gpus is not None:
        return relaunch_with_torchrun(args.gpus, sys.argv[1:] if args.argv is None else list(args.argv))
    return cmd_train(args, args.train_config)


COMMANDS = {"train": Command(_check, _run)}
