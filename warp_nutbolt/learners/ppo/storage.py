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

    def epoch_orders(self, epochs: int, generator: torch.Generator) -> torch.Tensor:
        """One shuffled order of every transition per epoch, [epochs, steps * worlds], drawn on
        the host (so CPU and CUDA runs shuffle alike) and moved to the device in one copy: a copy
        from pageable memory waits for the device, so once per update rather than per epoch."""
        total = self.steps * self.worlds
        return torch.stack([torch.randperm(total, generator=generator) for _ in range(epochs)]).to(self.obs.device)

    @staticmethod
    def minibatches(order: torch.Tensor, count: int):
        """Split one epoch's order into `count` index sets covering every transition once."""
        size = order.numel() // count
        for k in range(count):
            yield order[k * size : (k + 1) * size] if k < count - 1 else order[k * size :]
