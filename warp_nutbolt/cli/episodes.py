"""What is done with a recorded episode or a trained policy: `view` (Viser), `export-usd`,
`render` (GIF/MP4) and `export-policy` (ONNX/TorchScript)."""

from __future__ import annotations

import sys
from pathlib import Path

from warp_nutbolt.cli.command import Command
from warp_nutbolt.config.sim import ConfigError


def add_parsers(sub) -> None:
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


def cmd_export_usd(args) -> dict:
    from warp_nutbolt.viewer.usd_export import export_usd

    path = export_usd(args.episode, args.out, trial=args.trial, scene_only=args.scene_only)
    return {"written_to": str(path)}


def _check_episode(args) -> str:
    if not args.episode.is_file():
        raise ConfigError(f"{args.episode}: no such episode file (record one with `warp-nutbolt record`)")
    if args.command == "view" and not 0 < args.port < 65536:
        raise ConfigError(f"--port {args.port} is not a port; use 1-65535")
    if args.command == "export-usd" and args.out.suffix not in (".usd", ".usda", ".usdc"):
        raise ConfigError(f"{args.out}: a USD file name ends in .usd, .usda or .usdc")
    return "cpu"


def _run_render(args) -> dict:
    from warp_nutbolt.viewer.render_clip import render_clip

    return render_clip(args.episode, args.out, args.trial, args.width, args.height, args.every, args.fps)


def _check_policy(args) -> str:
    if not args.checkpoint.is_file():
        raise ConfigError(f"{args.checkpoint}: no such checkpoint; pass DIR/checkpoints/best.pt of a training run")
    return "cpu"


def _run_export_policy(args) -> dict:
    from warp_nutbolt.io.policy_export import export_policy

    graph, spec = export_policy(args.checkpoint, args.format, args.out)
    return {"written_to": str(graph), "spec": str(spec), "format": args.format}


COMMANDS = {
    "view": Command(_check_episode, cmd_view),
    "export-usd": Command(_check_episode, cmd_export_usd),
    "render": Command(_check_episode, _run_render),
    "export-policy": Command(_check_policy, _run_export_policy),
}
