"""Separate actor and critic MLPs, a Gaussian policy head and a running observation normaliser."""

from __future__ import annotations

import torch
from torch import nn

from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.learners.ppo.config import ACTIVATION_NAMES

ACTIVATIONS = dict(zip(ACTIVATION_NAMES, (nn.ELU, nn.ReLU, nn.Tanh, nn.SiLU)))


def mlp(inputs: int, hidden: tuple[int, ...], outputs: int, activation: str) -> nn.Sequential:
    layers, width = [], inputs
    for h in hidden:
        layers += [nn.Linear(width, h), ACTIVATIONS[activation]()]
        width = h
    layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


def batch_invariant_forward(net: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """`net(x)` with each row computed alike whatever the batch: a matrix product's summation
    order depends on the batch size (BLAS picks other kernels), so one trial replayed alone would
    act 1e-7 differently and, through contact, end elsewhere. A broadcast product summed over the
    last axis reduces every row the same way (checked on the CPU). For evaluation, not training:
    it holds a [batch, out, in] temporary."""
    for layer in net:
        x = (x.unsqueeze(1) * layer.weight).sum(-1) + layer.bias if isinstance(layer, nn.Linear) else layer(x)
    return x


class Actor(nn.Module):
    """Gaussian policy: an MLP gives the mean, one learned log std per action (state-independent)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, ...], activation: str, init_log_std: float, init_mean=()):
        super().__init__()
        if init_mean and len(init_mean) != action_dim:
            raise ConfigError(f"ppo.init_action_mean has {len(init_mean)} values; the task has {action_dim} actions (or leave it empty)")
        self.mean = mlp(obs_dim, hidden, action_dim, activation)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))
        with torch.no_grad():  # small initial weights: the first policy is the noise around `init_mean`
            self.mean[-1].weight.mul_(0.01)
            self.mean[-1].bias.copy_(torch.tensor(init_mean or [0.0] * action_dim))

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        # No argument validation: each check is a host sync on CUDA (three per rollout step and
        # per minibatch), and the rollout already guards against non-finite actions.
        return torch.distributions.Normal(self.mean(obs), self.log_std.exp().expand(obs.shape[0], -1), validate_args=False)


class Critic(nn.Module):
    def __init__(self, obs_dim: int, hidden: tuple[int, ...], activation: str):
        super().__init__()
        self.value = mlp(obs_dim, hidden, 1, activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.value(obs).squeeze(-1)


class RunningNorm(nn.Module):
    """Normalise by the running mean and variance of everything seen (parallel Welford update)."""

    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-8):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(eps, dtype=torch.float64))
        self.clip = clip

    @torch.no_grad()
    def update(self, x: torch.Tensor, reducer=None) -> None:
        """Fold a batch in; with a `reducer` the batch is every rank's (its moments are summed)."""
        x = x.reshape(-1, x.shape[-1]).to(torch.float64)
        moments = torch.cat([torch.tensor([x.shape[0]], dtype=torch.float64, device=x.device), x.sum(dim=0), (x * x).sum(dim=0)])
        if reducer is not None:
            reducer.sum_(moments)
        d = x.shape[1]
        n = moments[0]
        batch_mean = moments[1 : 1 + d] / n
        batch_var = torch.clamp(moments[1 + d :] / n - batch_mean**2, min=0.0)
        total = self.count + n
        delta = batch_mean - self.mean
        # In place: rollouts run under inference_mode, and the buffers must stay normal tensors.
        self.var.copy_((self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total)
        self.mean += delta * n / total
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = (x - self.mean.to(x.dtype)) / torch.sqrt(self.var.to(x.dtype) + 1e-8)
        return torch.clamp(z, -self.clip, self.clip)

    def inverse(self, z: torch.Tensor) -> torch.Tensor:
        """Back from normalised units (no clip undone: use with clip = inf)."""
        return z * torch.sqrt(self.var.to(z.dtype) + 1e-8) + self.mean.to(z.dtype)
