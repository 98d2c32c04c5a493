"""Generalised advantage estimation with the two time-limit treatments of the paper.

Per step t of a rollout [T, N]: delta_t = r_t + gamma * V_next - V(s_t) and
A_t = delta_t + gamma * lambda * A_{t+1} * (1 - ended_t), where ended_t = terminated or truncated:
the lambda-trace never crosses an episode boundary. What V_next is:

- not ended: V(s_{t+1}), the next observation of the rollout (or `last_values` at t = T - 1);
- terminated: 0;
- truncated, time-outs treated as terminal (`ppo` and the RT variants, SKRL's default): 0;
- truncated with partial-episode bootstrapping (`peb`): V of the *true final observation* of the
  episode (`final_values`), not of the observation after the reset.
"""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    final_values: torch.Tensor,
    last_values: torch.Tensor,
    gamma: float,
    lam: float,
    bootstrap_truncation: bool,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and return targets, both [T, N]. `final_values` [T, N] is V(final_obs_t), used
    only where truncated and `bootstrap_truncation`; `last_values` [N] is V(s_T)."""
    steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    next_advantage = torch.zeros_like(last_values)
    next_value = last_values
    term = terminated.to(rewards.dtype)
    trunc = truncated.to(rewards.dtype) * (1.0 - term)
    for t in reversed(range(steps)):
        ended = torch.clamp(term[t] + trunc[t], max=1.0)
        v_next = next_value * (1.0 - ended)
        if bootstrap_truncation:
            v_next = v_next + final_values[t] * trunc[t]
        delta = rewards[t] + gamma * v_next - values[t]
        next_advantage = delta + gamma * lam * (1.0 - ended) * next_advantage
        advantages[t] = next_advantage
        next_value = values[t]
    return advantages, advantages + values
