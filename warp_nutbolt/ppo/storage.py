"""Rollout storage, preallocated [T, N, ...] on the environment's device."""

from __future__ import annotations

import torch


class RolloutStorage:
    def __init__(self, steps: int, worlds: int, obs_dim: int, action_dim: int, device: torch.device):
        def z(*shape, dtype=torch.float32):
            return torch.zeros((steps, worlds, *shape), dtype=dtype, device=device)

        self.steps, self.worlds = steps, worlds
        self.obs = z(obs_dim)
        self.actions = z(action_dim)
        self.log_probs = z()
        self.values = z()
        self.rewards = z()
        self.terminated = z(dtype=torch.bool)
        self.truncated = z(dtype=torch.bool)
        self.final_values = z()
        self.advantages = z()
        self.returns = z()

    def minibatches(self, count: int, generator: torch.Generator):
        """Shuffled flat index sets covering every transition once."""
        total = self.steps * self.worlds
        order = torch.randperm(total, generator=generator).to(self.obs.device)
        size = total // count
        for k in range(count):
            yield order[k * size : (k + 1) * size] if k < count - 1 else order[k * size :]
