"""A recorded trial as a video clip, rendered offscreen on the CPU (no display, no GPU): the scene
the viewer draws (scene_from_episode.py), ray-traced by Newton's SensorCamera, the camera framed
on the nut and following it, with the time and the nut's turns written on each frame.

GIF needs nothing more than this package; MP4 needs imageio-ffmpeg (`pip install 'warp-nutbolt[video]'`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

CLIP_SUFFIXES = (".gif", ".mp4")

CAMERA_DISTANCE = 0.22
"""Camera distance from the nut [m]: on the side away from the arm's base, a little to one side
and above, so that the arm does not stand between them."""
CAMERA_FOV = 0.7
"""Vertical field of view [rad]."""


class ClipError(ValueError):
    """The clip cannot be written as asked; the message says why and what to do."""


def look_at(eye: np.ndarray, target: np.ndarray):
    """The camera transform at `eye` looking at `target`, z up (SensorCamera looks along its -z, y up)."""
    import warp as wp

    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rotation = np.stack([right, up, -forward], axis=1)
    return wp.transformf(wp.vec3f(*eye.astype(np.float32)), wp.quat_from_matrix(wp.mat33f(*rotation.flatten().tolist())))


def clip_frames(frames: int, every: int) -> list[int]:
    """The recorded frames the clip shows: every `every`-th from the first, and the last."""
    shown = list(range(0, frames, every))
    if shown[-1] != frames - 1:
        shown.append(frames - 1)
    return shown


def render_trial(episode_path: Path, trial: int = 0, width: int = 320, height: int = 240, every: int = 5) -> list[np.ndarray]:
    """The trial's frames as RGB images [height, width, 3] uint8, one per shown recorded frame."""
    import warp as wp
    from newton.sensors import SensorCamera
    from PIL import Image, ImageDraw

    from warp_nutbolt.io.episode_file import read_episode
    from warp_nutbolt.viewer.scene_from_episode import EpisodeScene

    episode = read_episode(episode_path)
    trials = episode["body_q"].shape[0]
    if not 0 <= trial < trials:
        raise ClipError(f"{episode_path} holds trials 0-{trials - 1}, not {trial}; pass --trial from that range")
    scene = EpisodeScene(episode)
    model = scene.model
    camera = SensorCamera(model)
    camera.create_default_light()
    rays = SensorCamera.compute_camera_rays_pinhole(width, height, camera_fov=CAMERA_FOV, device=model.device)
    image = camera.allocate_image_color(1, width, height)
    nut = scene.scene.layout.nut_body
    away = np.asarray(scene.cfg.scene.bolt_position, dtype=float)
    away[2] = 0.0
    away /= np.linalg.norm(away)
    side = np.cross([0.0, 0.0, 1.0], away)
    offset = CAMERA_DISTANCE * (0.9 * away - 0.4 * side + np.array([0.0, 0.0, 0.35]))
    times, turns = episode["time"], episode["nut_turns"][trial]
    images = []
    for frame in clip_frames(len(times), every):
        state = scene.pose(trial, frame)
        model.bvh_refit_shapes(state)  # the ray tracer's bounds follow the posed bodies
        target = scene.world_poses(trial, frame)[nut, :3] + np.array([0.0, 0.0, 0.015])  # the nut and the fingertips
        view = wp.array([look_at(target + offset, target)], dtype=wp.transformf, device=model.device)
        camera.update(state, view, rays, color_image=image)
        rgb = image.numpy()[0].reshape(height, width).view(np.uint8).reshape(height, width, 4)[..., :3]
        picture = Image.fromarray(np.ascontiguousarray(rgb))
        ImageDraw.Draw(picture).text((6, 4), f"t = {times[frame]:5.2f} s   nut turns = {turns[frame]:+.2f}", fill=(255, 255, 255))
        images.append(np.asarray(picture))
    return images


def write_clip(images: list[np.ndarray], out: Path, fps: float) -> Path:
    """Write the frames as a GIF or an MP4 (by `out`'s suffix), atomically."""
    from warp_nutbolt.io.atomic_write import atomic_file

    out = Path(out)
    if out.suffix not in CLIP_SUFFIXES:
        raise ClipError(f"{out}: a clip is a .gif or an .mp4 file")
    if out.suffix == ".gif":
        from PIL import Image

        pictures = [Image.fromarray(a) for a in images]
        with atomic_file(out, "wb") as f:
            pictures[0].save(f, format="GIF", save_all=True, append_images=pictures[1:], duration=round(1000 / fps), loop=0)
        return out
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio's MP4 writer needs its ffmpeg)
    except ImportError:
        raise ClipError("an MP4 clip needs imageio-ffmpeg: pip install 'warp-nutbolt[video]', or write a .gif") from None
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    try:
        with imageio.get_writer(tmp, fps=fps, codec="libx264") as writer:
            for a in images:
                writer.append_data(a)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def render_clip(episode: Path, out: Path, trial: int = 0, width: int = 320, height: int = 240, every: int = 5, fps: float = 20.0) -> dict:
    """Render one trial to `out`; returns what was written."""
    if Path(out).suffix not in CLIP_SUFFIXES:
        raise ClipError(f"{out}: a clip is a .gif or an .mp4 file")
    if every < 1 or width < 16 or height < 16 or not (fps > 0 and math.isfinite(fps)):
        raise ClipError("--every must be at least 1, --width and --height at least 16, --fps positive")
    images = render_trial(episode, trial, width, height, every)
    write_clip(images, out, fps)
    return {"written_to": str(out), "frames": len(images), "width": width, "height": height, "fps": fps, "trial": trial}
