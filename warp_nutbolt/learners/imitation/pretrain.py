"""Behaviour cloning from the scripted expert before PPO: the actor's mean fitted to the expert's
actions and the critic to the expert's discounted returns, on the expert's own observations.

PPO from scratch never closed the fingers on the nut in a CPU run (docs/reproduction.md): the grasp is
the exploration bottleneck. Started from the expert's behaviour, PPO has a policy that already
unscrews some nuts and a critic that already knows what that is worth, and improves from there.
"""

from __future__ import annotations

import torch


def update_normalisers(agent, obs: torch.Tensor, returns: torch.Tensor) -> None:
    """Fold new samples into the observation and value normalisers (where the agent uses them)."""
    if agent.cfg.normalize_obs:
        agent.norm.update(obs)
    if agent.cfg.normalize_value:
        agent.value_norm.update(returns.reshape(-1, 1))


def fit_to_expert(agent, data: dict[str, torch.Tensor], steps: int, lr: float, batch: int, generator: torch.Generator) -> dict:
    """Fit the actor's mean to `data["actions"]` and the critic to `data["returns"]` on
    `data["obs"]` with the normalisers as they stand; returns the first and last losses."""
    obs, actions, returns = data["obs"], data["actions"], data["returns"]
    z = agent._normalise(obs)
    targets = agent.value_norm(returns.reshape(-1, 1)).reshape(-1) if agent.cfg.normalize_value else returns
    params = [*agent.actor.parameters(), *agent.critic.parameters()]
    optimizer = torch.optim.Adam(params, lr=lr)
    history = []
    for i in range(steps):
        idx = torch.randint(0, obs.shape[0], (min(batch, obs.shape[0]),), generator=generator).to(obs.device)
        bc = ((agent.actor.mean(z[idx]) - actions[idx]) ** 2).mean()
        value = ((agent.critic(z[idx]).reshape(-1) - targets[idx]) ** 2).mean()
        optimizer.zero_grad(set_to_none=True)
        (bc + value).backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        optimizer.step()
        if i == 0 or i == steps - 1:
            history.append({"step": i + 1, "bc_loss": float(bc.detach()), "value_loss": float(value.detach())})
    return {"samples": int(obs.shape[0]), "steps": steps, "first": history[0], "last": history[-1]}


def pretrain_from_expert(agent, data: dict[str, torch.Tensor], steps: int, lr: float, batch: int, generator: torch.Generator) -> dict:
    """`data` from `experts/rollout.expert_dataset`; returns the first and last losses."""
    update_normalisers(agent, data["obs"], data["returns"])
    return fit_to_expert(agent, data, steps, lr, batch, generator)
