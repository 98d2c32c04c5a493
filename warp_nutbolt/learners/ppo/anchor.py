"""A frozen copy of the actor that PPO is held near (PPOConfig.anchor_coef).

After imitation the policy is narrow (sigma 0.02) and its successes lie within a few
hundredths of an action of its mean; PPO's advantages from a few hundred transitions are noisy
enough to walk it off them. The penalty KL(pi_anchor || pi) keeps it near the policy it started
from while the advantages say where to go, as DAPG's behaviour-cloning term does."""

from __future__ import annotations

import torch
from torch.func import functional_call

from warp_nutbolt.learners.ppo.networks import Actor


class PolicyAnchor:
    """The actor's weights at one moment; `mean(z)` is that actor's mean action, `log_std` its
    exploration. Not a module of the agent: its tensors travel in the checkpoint beside it, so
    a checkpoint with one loads into a run without one and back."""

    def __init__(self, actor: Actor, state: dict | None = None):
        """The actor's weights now, or those in `state` (a checkpoint's), on the actor's device."""
        self.actor = actor
        if state is None:
            self.params = {k: v.detach().clone() for k, v in actor.mean.named_parameters()}
            self.log_std = actor.log_std.detach().clone()
        else:
            device = actor.log_std.device
            self.params = {k: v.to(device) for k, v in state["params"].items()}
            self.log_std = state["log_std"].to(device)

    @torch.no_grad()
    def mean(self, z: torch.Tensor) -> torch.Tensor:
        return functional_call(self.actor.mean, self.params, (z,))

    def kl_to(self, anchor_mean: torch.Tensor, dist: torch.distributions.Normal) -> torch.Tensor:
        """Mean over the rows of KL(anchor || dist), summed over the actions."""
        anchor = torch.distributions.Normal(anchor_mean, self.log_std.exp().expand_as(anchor_mean), validate_args=False)
        return torch.distributions.kl_divergence(anchor, dist).sum(-1).mean()

    def state(self) -> dict:
        return {"params": self.params, "log_std": self.log_std}
