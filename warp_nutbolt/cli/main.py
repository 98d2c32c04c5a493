"""`warp-nutbolt` command line: simulate, train, evaluate, view and export the nut-unscrewing task.

Misuse (bad flags or values) exits with status 2 and a message that names the problem and the
fix; a physics failure (buffer overflow) exits with status 1.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

from warp_nutbolt.config.sim import THREAD_MODELS, ConfigError, SimConfig, config_from_dict
from warp_nutbolt.config.task import VARIANTS
from warp_nutbolt.config.train import PRESETS as TRAIN_PRESETS
from warp_nutbolt.hardware.export import DEFAULT_LOOKAHEAD
from warp_nutbolt.hardware.limits import add_motion_limit_arguments
from warp_nutbolt.sysid.commands import SYSID_COMMANDS, add_sysid_parsers, check_sysid_args

VARIANT_NAMES = tuple(VARIANTS)


def _int_at_least(minimum: int):
    """An argparse type: a whole number no smaller than `minimum`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; give a whole number such as 4") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} must be at least {minimum}")
        return value

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; give one such as 3 or 0.5") from None
    if not (value >= 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{value} must be a finite number of at least 0")
    return value


def _setting(text: str) -> tuple[list[str], object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r} is not KEY=VALUE (e.g. reward.im_near_nut_only=true)")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f'{text!r}: the value must be JSON (true, 0.5, "text", [1, 2])') from None
    return key.split("."), parsed


def _put_setting(env: dict, path: list[str], value) -> None:
    """One `--set` env setting into the nested overrides `env` (a dotted key names a group)."""
    group = env
    for name in path[:-1]:
        group = group.setdefault(name, {})
        if not isinstance(group, dict):
            raise ConfigError(f"--set {'.'.join(path)}: {name} is a value, not a group")
    group[path[-1]] = value


EVAL_FLAG_SETTINGS = {"thread": "--thread", "episode_length": "--episode-length", "worlds": "--trials", "seed": "--seed", "device": "--device", "variant": "--checkpoint with a policy of that variant (the expert plays rt-ir)"}
"""Env fields that eval sets from its own flags, so `--set` may not."""


def _expert_env_settings(args) -> dict:
    """`eval --set`'s env overrides. Only the scripted expert takes them: a checkpoint is judged
    in the env it trained in (its config), and the expert has no PPO fields."""
    env: dict = {}
    if args.settings and not args.expert:
        raise ConfigError("eval --set applies to --expert; a checkpoint is evaluated with the env settings it trained with")
    for path, value in args.settings:
        if path[0] == "ppo":
            raise ConfigError(f"--set {'.'.join(path)}: the scripted expert has no PPO settings; set env fields only")
        if path[0] in EVAL_FLAG_SETTINGS:
            raise ConfigError(f"--set {path[0]}: eval has its own flag for it; use {EVAL_FLAG_SETTINGS[path[0]]}")
        _put_setting(env, path, value)
    return env


def _device(text: str) -> str:
    if text == "cpu" or text == "cuda" or (text.startswith("cuda:") and text[5:].isdigit()):
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not a device; use cpu, cuda or cuda:N")


def _common(p: argparse.ArgumentParser, worlds: int) -> None:
    p.add_argument("--device", type=_device, default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    p.add_argument("--worlds", type=_positive_int, default=worlds, help=f"number of batched worlds (default {worlds})")
    p.add_argument("--thread", choices=THREAD_MODELS, default="helix", help="thread model (default helix; sdf needs CUDA)")


def _scene_settings(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set", dest="settings", action="append", type=_setting, default=[], metavar="KEY=VALUE",
        help='set a scene (SimConfig) field, nested with dots, VALUE in JSON (e.g. sdf.thread_mesh="coarse", collide_every=2); repeatable',
    )  # fmt: skip


class ReasonFirstParser(argparse.ArgumentParser):
    """Misuse prints one line, the reason, and where the usage is (argparse's default puts the
    whole usage first); the sub-command parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = ReasonFirstParser(prog="warp-nutbolt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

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

    add_sysid_parsers(sub, _positive_int, _device)

    view = sub.add_parser("view", help="serve a Viser app in the browser that replays an episode file")
    view.add_argument("episode", type=Path)
    view.add_argument("--port", type=int, default=8080)
    view.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    ep = sub.add_parser("export-policy", help="write a checkpoint's policy as ONNX or TorchScript, with a JSON spec of its inputs and outputs")
    ep.add_argument("checkpoint", type=Path, help="DIR/checkpoints/best.pt of a training run, or a released policy file")
    ep.add_argument("--format", required=True, choices=("onnx", "torchscript"))
    ep.add_argument("--out", required=True, type=Path, help="graph file to write; the spec goes beside it as FILE.json")
    rc = sub.add_parser("render", help="render one recorded trial offscreen on the CPU to a GIF or MP4 clip")
    rc.add_argument("episode", type=Path)
    rc.add_argument("--out", required=True, type=Path, help="clip to write: .gif, or .mp4 (needs imageio-ffmpeg)")
    rc.add_argument("--trial", type=int, default=0)
    rc.add_argument("--width", type=int, default=320)
    rc.add_argument("--height", type=int, default=240)
    rc.add_argument("--every", type=int, default=5, help="show every N-th recorded policy step (default 5: 4x real time at --fps 20)")
    rc.add_argument("--fps", type=float, default=20.0)
    usd = sub.add_parser("export-usd", help="write an episode (or its static scene) as a USD stage")
    usd.add_argument("episode", type=Path)
    usd.add_argument("out", type=Path, help="USD file to write (.usd, .usda or .usdc)")
    usd.add_argument("--trial", type=int, default=0)
    usd.add_argument("--scene-only", action="store_true", help="the static scene at the first frame, no time samples")

    where = train.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=Path, help="new run directory")
    where.add_argument(
        "--resume", type=Path, metavar="DIR", help="continue the run in DIR exactly (only --iterations may change)"
    )
    for command in sub.choices.values():
        command.add_argument("--verbose", action="store_true", help="show Warp's own messages (its banner and every kernel module load)")
    return parser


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


SCENE_FLAG_SETTINGS = {"worlds": "--worlds", "device": "--device", "thread": "--thread", "graph_capture": "--no-graph (bench)"}
"""SimConfig fields that demo and bench set from their own flags, so `--set` may not."""


def _config(args) -> SimConfig:
    """The scene demo and bench build: their flags, then `--set` SimConfig fields."""
    sim: dict = {}
    for path, value in getattr(args, "settings", None) or ():
        if path[0] in SCENE_FLAG_SETTINGS:
            raise ConfigError(f"--set {path[0]}: {args.command} has its own flag for it; use {SCENE_FLAG_SETTINGS[path[0]]}")
        _put_setting(sim, path, value)
    graph = not getattr(args, "no_graph", False)
    return config_from_dict(SimConfig, sim | {"worlds": args.worlds, "device": args.device, "thread": args.thread, "graph_capture": graph}, strict=True)


def _settings_record(args) -> dict:
    """The `--set` settings as a command's JSON records them: dotted key to value."""
    return {".".join(path): value for path, value in args.settings}


def _check_device(parser: argparse.ArgumentParser, device: str) -> None:
    import warp as wp

    if device.startswith("cuda") and not wp.is_cuda_available():
        parser.error(f"--device {device}: no CUDA device is available here; use --device cpu")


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


def cmd_record(args) -> dict:
    from warp_nutbolt.evaluation.recorder import record_expert, record_policy, record_scripted

    if args.scripted:
        path = record_scripted(args.out, worlds=args.trials, grasps=args.grasps, device=args.device)
    elif args.expert:
        path = record_expert(args.out, trials=args.trials, seed=args.seed, device=args.device, steps=args.steps)
    else:
        path = record_policy(args.checkpoint, args.out, trials=args.trials, seed=args.seed, device=args.device, steps=args.steps)
    return {"written_to": str(path)}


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


HARDWARE_COMMANDS = ("export-trajectory", "check-trajectory", "play-ur", "replay-trajectory")


def cmd_view(args) -> dict:
    from warp_nutbolt.viewer.app import EpisodeViewer

    viewer = EpisodeViewer(args.episode, host=args.host, port=args.port)
    print(f"warp-nutbolt: viewing {args.episode} at {viewer.url} (Ctrl-C to stop)", file=sys.stderr)
    try:
        viewer.run()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return {"viewed": str(args.episode)}


def eval_progress(lines: int = 10):
    """A `progress(step, steps)` for `eval` that prints about `lines` lines to stderr, so that a
    long evaluation (minutes on a CPU, or on the sdf thread) shows how far a cut one got."""
    import time

    start = time.perf_counter()

    def report(step: int, steps: int) -> None:
        if step == steps or step % max(1, -(-steps // lines)) == 0:
            print(f"warp-nutbolt: eval step {step}/{steps}, {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)

    return report


def cmd_export_usd(args) -> dict:
    from warp_nutbolt.viewer.usd_export import export_usd

    path = export_usd(args.episode, args.out, trial=args.trial, scene_only=args.scene_only)
    return {"written_to": str(path)}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import warp as wp

    # Warp logs a banner and ~70 module-load lines at INFO; warnings and errors still show.
    wp.config.log_level = wp.LOG_INFO if args.verbose else wp.LOG_WARNING
    try:
        if args.command == "train":
            cfg = _train_config(args)
            device = cfg.device
            if args.gpus is not None:
                import os

                if "WORLD_SIZE" in os.environ:
                    raise ConfigError("--gpus starts torchrun itself; under torchrun leave it out")
                if not device.startswith("cuda"):
                    raise ConfigError(
                        "--gpus needs --device cuda; for CPU processes run torchrun --nproc-per-node N -m warp_nutbolt train ..."
                    )
                _check_device(parser, device)
                return relaunch_with_torchrun(args.gpus, sys.argv[1:] if argv is None else list(argv))
        elif args.command == "eval":
            device = args.device
            args.env_settings = _expert_env_settings(args)
            if args.checkpoint is not None and not args.checkpoint.is_file():
                raise ConfigError(f"--checkpoint {args.checkpoint}: no such file; pass DIR/checkpoints/best.pt of a training run")
            if args.thread is not None:
                from warp_nutbolt.config.sim import validate

                validate(SimConfig(device=device, thread=args.thread))  # sdf on the CPU: say so before loading anything
        elif args.command in SYSID_COMMANDS:
            device = args.device
            check_sysid_args(args)
        elif args.command == "table":
            device = "cpu"
            missing = [str(d) for d in args.dirs if not (d / "eval.json").is_file()]
            if missing:
                raise ConfigError(f"no eval.json in {', '.join(missing)}; run `warp-nutbolt eval --out DIR` first")
        elif args.command == "export-policy":
            device = "cpu"
            if not args.checkpoint.is_file():
                raise ConfigError(f"{args.checkpoint}: no such checkpoint; pass DIR/checkpoints/best.pt of a training run")
        elif args.command == "render":
            device = "cpu"
            if not args.episode.is_file():
                raise ConfigError(f"{args.episode}: no such episode file (record one with `warp-nutbolt record`)")
        elif args.command in ("view", "export-usd"):
            device = "cpu"
            if not args.episode.is_file():
                raise ConfigError(f"{args.episode}: no such episode file (record one with `warp-nutbolt record`)")
            if args.command == "view" and not 0 < args.port < 65536:
                raise ConfigError(f"--port {args.port} is not a port; use 1-65535")
            if args.command == "export-usd" and args.out.suffix not in (".usd", ".usda", ".usdc"):
                raise ConfigError(f"{args.out}: a USD file name ends in .usd, .usda or .usdc")
        elif args.command in HARDWARE_COMMANDS:
            device = getattr(args, "device", "cpu")
            paths = [args.episode] if args.command == "export-trajectory" else getattr(args, "files", None) or [args.file]
            for path in paths:
                if not path.is_file():
                    raise ConfigError(f"{path}: no such file")
            if args.command == "export-trajectory" and (
                args.rate <= 0 or min(args.velocity, args.acceleration, args.jerk, args.clip_per_step) <= 0
            ):
                raise ConfigError("--rate, --velocity, --acceleration, --jerk and --clip-per-step must be positive")
            if args.command == "export-trajectory" and args.lookahead < 0:
                raise ConfigError(f"--lookahead {args.lookahead} is negative; give 0 or more waypoints")
            if args.command == "export-trajectory":
                from warp_nutbolt.hardware.limits import UR5E

                for flag in ("velocity", "acceleration", "jerk", "clip_per_step"):
                    if getattr(args, flag) > getattr(UR5E, flag):
                        raise ConfigError(
                            f"--{flag.replace('_', '-')} {getattr(args, flag):g} exceeds the UR5e's own {getattr(UR5E, flag):.4g} "
                            "(hardware/limits.py UR5E); give at most that"
                        )
        elif args.command == "record":
            device = args.device
            if args.checkpoint is not None and not args.checkpoint.is_file():
                raise ConfigError(f"--checkpoint {args.checkpoint}: no such file; pass DIR/checkpoints/best.pt of a training run")
        else:
            _config(args)  # validate before anything heavy
            device = args.device
    except ConfigError as err:
        _misuse(err)
    _check_device(parser, device)
    from warp_nutbolt.evaluation.recorder import IncompatibleCheckpoint
    from warp_nutbolt.hardware.check import TrajectoryError, TrajectoryFileError
    from warp_nutbolt.io.checkpoint import CheckpointError
    from warp_nutbolt.io.episode_file import EpisodeFileError
    from warp_nutbolt.io.run_lock import RunLocked
    from warp_nutbolt.sim.simulator import CapacityOverflow
    from warp_nutbolt.sysid.log import LogError
    from warp_nutbolt.viewer.render_clip import ClipError

    try:
        if args.command == "train":
            result = cmd_train(args, cfg)
        elif args.command == "record":
            result = cmd_record(args)
        elif args.command in HARDWARE_COMMANDS:
            result = cmd_hardware(args)
        elif args.command == "eval":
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
            result = {k: r[k] for k in ("variant", "start", "trials", "success_rate", "success_rate_wilson95", "separation_time_s", "phase") if k in r} | {
                "out": str(args.out)
            }
        elif args.command in SYSID_COMMANDS:
            from warp_nutbolt.sysid.commands import run_sysid_command

            result = run_sysid_command(args)
        elif args.command == "table":
            from warp_nutbolt.evaluation.report import table

            table(args.dirs, args.out)
            result = {"written_to": str(args.out)}
        elif args.command == "view":
            result = cmd_view(args)
        elif args.command == "export-usd":
            result = cmd_export_usd(args)
        elif args.command == "render":
            from warp_nutbolt.viewer.render_clip import render_clip

            result = render_clip(args.episode, args.out, args.trial, args.width, args.height, args.every, args.fps)
        elif args.command == "export-policy":
            from warp_nutbolt.io.policy_export import export_policy

            graph, spec = export_policy(args.checkpoint, args.format, args.out)
            result = {"written_to": str(graph), "spec": str(spec), "format": args.format}
        else:
            result = {"demo": cmd_demo, "bench": cmd_bench}[args.command](args)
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
