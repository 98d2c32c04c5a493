"""What several command groups share: argument types, the `--set KEY=VALUE` settings, the
scene flags of demo and bench, and the CUDA check."""

from __future__ import annotations

import argparse
import json

from warp_nutbolt.config.from_dict import config_from_dict
from warp_nutbolt.config.sim import THREAD_MODELS, ConfigError, SimConfig
from warp_nutbolt.config.task import VARIANTS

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
