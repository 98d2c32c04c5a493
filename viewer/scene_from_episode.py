"""Rebuild an episode's scene (one world) and pose it at any recorded frame."""

from __future__ import annotations

import numpy as np

from warp_nutbolt.config.from_dict import config_from_dict
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.io.episode_file import Episode


class EpisodeScene:
    def __init__(self, episode: Episode):
        from warp_nutbolt.sim.scene import build_scene

        cfg = config_from_dict(SimConfig, episode.metadata["sim_config"])
        # One CPU world is enough to show any trial; the helix scene needs no CUDA (the SDF one does).
        self.cfg = cfg.replace(worlds=1, device="cpu", thread="helix")
        self.episode = episode
        self.scene = build_scene(self.cfg)
        self.model = self.scene.model
        self.state = self.model.state()
        self.origin = self.scene.world_origins()[0]
        bodies = self.scene.layout.bodies
        if episode["body_q"].shape[2] != bodies:
            raise ValueError(f"the episode holds {episode['body_q'].shape[2]} bodies per world, the rebuilt scene {bodies}")

    def world_poses(self, trial: int, frame: int) -> np.ndarray:
        """Body poses [B, 7] in the model's global frame."""
        q = self.episode["body_q"][trial, frame].astype(np.float64)
        q[:, :3] += self.origin
        return q

    def pose(self, trial: int, frame: int):
        """The model state posed at (trial, frame)."""
        self.state.body_q.assign(self.world_poses(trial, frame).astype(np.float32))
        return self.state
