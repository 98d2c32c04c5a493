"""The point-mass toy task behind the same interface as the nut task (`UnscrewEnv`): learners/ppo/vec_env.py's VecEnv."""

from __future__ import annotations

import torch
import warp as wp

from warp_nutbolt.io.checkpoint import assign_saved_arrays
from warp_nutbolt.kernels.point_mass import PointMassSpec, point_mass_reset_kernel, point_mass_step_kernel
from warp_nutbolt.learners.ppo.vec_env import StepExtras


class PointMassEnv:
    def __init__(self, device: str = "cpu", worlds: int = 64, seed: int = 0, episode_length: int = 50, time_input: bool = False, max_step: float = 0.1):
        self.device = wp.get_device(device)
        self.torch_device = torch.device("cpu" if self.device.is_cpu else f"cuda:{self.device.ordinal}")
        self.num_worlds = worlds
        self.obs_dim = 7 if time_input else 6
        self.action_dim = 2
        self.policy_dt = 1.0
        spec = self.spec = PointMassSpec()
        spec.max_step, spec.episode_length, spec.success_radius = max_step, episode_length, 0.05
        spec.time_input, spec.seed = int(time_input), seed
        with wp.ScopedDevice(self.device):
            self.episode = wp.full(worlds, -1, dtype=wp.int32)
            self.pos = wp.zeros(worlds, dtype=wp.vec2)
            self.goal = wp.zeros(worlds, dtype=wp.vec2)
            self.step_count = wp.zeros(worlds, dtype=wp.int32)
            self.obs = wp.zeros((worlds, self.obs_dim), dtype=float)
            self.final_obs = wp.zeros((worlds, self.obs_dim), dtype=float)
            self.actions = wp.zeros((worlds, 2), dtype=float)
            self.reward = wp.zeros(worlds, dtype=float)
            self.success = wp.zeros(worlds, dtype=float)
            self.truncated = wp.zeros(worlds, dtype=wp.bool)
        t = wp.to_torch
        self.actions_t, self.obs_t, self.reward_t, self.truncated_t = t(self.actions), t(self.obs), t(self.reward), t(self.truncated)
        self.terminated_t = torch.zeros(worlds, dtype=torch.bool, device=self.torch_device)
        self.extras = StepExtras(final_obs=t(self.final_obs), reward_terms={"distance": self.reward_t}, metrics={"success": t(self.success)})

    def reset(self) -> torch.Tensor:
        wp.launch(point_mass_reset_kernel, dim=self.num_worlds, inputs=[self.spec, self.episode, self.pos, self.goal, self.step_count, self.obs], device=self.device)
        return self.obs_t

    def step(self, actions: torch.Tensor):
        self.actions_t.copy_(actions)
        wp.launch(
            point_mass_step_kernel,
            dim=self.num_worlds,
            inputs=[self.spec, self.actions, self.episode, self.pos, self.goal, self.step_count],
            outputs=[self.obs, self.final_obs, self.reward, self.success, self.truncated],
            device=self.device,
        )
        return self.obs_t, self.reward_t, self.terminated_t, self.truncated_t, self.extras

    def state_arrays(self) -> dict:
        return {"episode": self.episode, "pos": self.pos, "goal": self.goal, "step": self.step_count, "obs": self.obs}

    def load_state(self, arrays: dict) -> None:
        assign_saved_arrays(self.state_arrays(), arrays)

    def end_iteration(self, episodes: int, success_rate: float | None, sum_over_ranks=None) -> dict:
        return {}  # no curriculum
