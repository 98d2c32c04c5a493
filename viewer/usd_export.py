"""Write an episode (or just its scene) as a USD stage, through Newton's ViewerUSD and pxr.

Z up, 1 m per unit, one time sample per recorded frame at the episode's frame rate (20 Hz).
Newton's ViewerUSD writes the model's collision shapes under /root/model; we add the real
threaded nut and bolt meshes under /root/threaded with pxr, the nut time-sampled with its body.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from warp_nutbolt.io.episode_file import EpisodeFileError, read_episode
from warp_nutbolt.viewer.scene_from_episode import EpisodeScene


def _add_mesh(stage, path: str, mesh):
    from pxr import UsdGeom, Vt

    prim = UsdGeom.Mesh.Define(stage, path)
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(mesh.vertices.astype(np.float32)))
    tris = mesh.triangles.reshape(-1, 3)
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(tris), 3, dtype=np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(tris.reshape(-1).astype(np.int32)))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    return prim


def export_usd(episode_path: Path, out: Path, trial: int = 0, scene_only: bool = False) -> Path:
    from newton.viewer import ViewerUSD
    from pxr import Gf, UsdGeom

    ep = read_episode(episode_path)
    if not 0 <= trial < ep.trials:
        raise EpisodeFileError(f"--trial {trial} is not in {episode_path} (it holds trials 0..{ep.trials - 1})")
    es = EpisodeScene(ep)
    fps = round(1.0 / ep.metadata["policy_dt"])
    frames = 1 if scene_only else ep.frames
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=out.suffix or ".usd")
    os.close(fd)
    os.unlink(tmp)  # ViewerUSD creates the layer itself
    try:
        viewer = ViewerUSD(tmp, fps=fps, up_axis="Z", num_frames=None)
        viewer.set_model(es.model)
        stage = viewer.stage
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        bolt = _add_mesh(stage, "/root/threaded/bolt", es.scene.nut_meshes["bolt"])
        UsdGeom.Xformable(bolt).AddTranslateOp().Set(Gf.Vec3d(*(es.origin + es.cfg.scene.bolt_position)))
        nut = _add_mesh(stage, "/root/threaded/nut", es.scene.nut_meshes["nut"])
        nut_xf = UsdGeom.Xformable(nut)
        translate, orient = nut_xf.AddTranslateOp(), nut_xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
        nut_body = ep.metadata["nut_body"]
        for k in range(frames):
            state = es.pose(trial, k)
            viewer.begin_frame(k / fps)
            viewer.log_state(state)
            viewer.end_frame()
            p = es.world_poses(trial, k)[nut_body]
            at = () if scene_only else (float(k),)  # the static scene gets default values, no samples
            translate.Set(Gf.Vec3d(*p[:3]), *at)
            orient.Set(Gf.Quatd(float(p[6]), Gf.Vec3d(*p[3:6])), *at)
        viewer.close()
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out
