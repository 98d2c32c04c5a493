"""The PPO learner: act during rollouts, then update from a filled RolloutStorage."""

from __future__ import annotations

import torch
from torch import nn

from warp_nutbolt.ppo.config import PPOConfig
from warp_nutbolt.ppo.distributed import Reducer
from warp_nutbolt.ppo.gae import compute_gae
from warp_nutbolt.ppo.kl_schedule import KLAdaptiveLR
from warp_nutbolt.ppo.networks import Actor, Critic, RunningNorm, batch_invariant_forward
from warp_nutbolt.ppo.storage import RolloutStorage


class PPOAgent(nn.Module):
    def __init__(self, cfg: PPOConfig, obs_dim: int, action_dim: int, device: torch.device, reducer: Reducer = Reducer()):
        super().__init__()
        self.cfg, self.reducer = cfg, reducer
        self.actor = Actor(obs_dim, action_dim, cfg.actor_hidden, cfg.activation, cfg.init_log_std)
        self.critic = Critic(obs_dim, cfg.critic_hidden, cfg.activation)
        self.norm = RunningNorm(obs_dim)
        self.to(device)
        for p in [*self.parameters(), *self.buffers()]:
            reducer.broadcast_(p.data)  # every rank starts from rank 0's networks
        # Fused Adam on CUDA: one kernel per step instead of several per parameter tensor (the
        # update is launch-bound at these network sizes).
        fused = {"fused": True} if torch.device(device).type == "cuda" else {}
        self.optimizer = torch.optim.Adam([*self.actor.parameters(), *self.critic.parameters()], lr=cfg.learning_rate, **fused)
        self.schedule = KLAdaptiveLR(cfg.learning_rate, threshold=cfg.kl_threshold, min_lr=cfg.min_lr, max_lr=cfg.max_lr)

    def _normalise(self, obs: torch.Tensor) -> torch.Tensor:
        return self.norm(obs) if self.cfg.normalize_obs else obs

    @torch.inference_mode()
    def act(self, obs: torch.Tensor, update_norm: bool = True):
        """Sample actions; returns (actions, log_probs, values)."""
        if update_norm and self.cfg.normalize_obs:
            self.norm.update(obs, self.reducer)
        z = self._normalise(obs)
        dist = self.actor.distribution(z)
        actions = dist.sample()
        return actions, dist.log_prob(actions).sum(-1), self.critic(z)

    def _average_gradients(self) -> None:
        """All ranks step with the mean gradient (one flat all-reduce)."""
        if self.reducer.world_size == 1:
            return
        params = [p for p in [*self.actor.parameters(), *self.critic.parameters()] if p.grad is not None]
        flat = torch.cat([p.grad.reshape(-1) for p in params])
        self.reducer.mean_(flat)
        offset = 0
        for p in params:
            n = p.grad.numel()
            p.grad.copy_(flat[offset : offset + n].view_as(p.grad))
            offset += n

    @torch.inference_mode()
    def act_deterministic(self, obs: torch.Tensor, batch_invariant: bool = False) -> torch.Tensor:
        """The policy's mean action; `batch_invariant` makes each row independent of the batch
        size (slower), so that a trial evaluated alone acts exactly as in its batch."""
        z = self._normalise(obs)
        return batch_invariant_forward(self.actor.mean, z) if batch_invariant else self.actor.mean(z)

    @torch.inference_mode()
    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self._normalise(obs))

    def update(self, storage: RolloutStorage, last_values: torch.Tensor, bootstrap_truncation: bool, generator: torch.Generator) -> dict:
        """GAE, then `epochs` x `minibatches` clipped-surrogate steps; returns the update's statistics."""
        c = self.cfg
        adv, ret = compute_gae(
            storage.rewards, storage.values, storage.terminated, storage.truncated,
            storage.final_values, last_values, c.gamma, c.lam, bootstrap_truncation,
        )  # fmt: skip
        storage.advantages.copy_(adv)
        storage.returns.copy_(ret)
        obs = storage.obs.flatten(0, 1)
        actions = storage.actions.flatten(0, 1)
        old_logp = storage.log_probs.flatten(0, 1)
        old_v = storage.values.flatten(0, 1)
        returns = ret.flatten(0, 1)
        advantages = adv.flatten(0, 1)
        # Normalised by the moments of every rank's batch, so all ranks scale alike.
        m = self.reducer.sum_(torch.stack([torch.tensor(float(advantages.numel()), device=advantages.device), advantages.sum(), (advantages**2).sum()]))
        mean = m[1] / m[0]
        std = torch.sqrt(torch.clamp((m[2] - m[0] * mean**2) / (m[0] - 1), min=0.0))
        advantages = (advantages - mean) / (std + 1e-8)
        z_all = self._normalise(obs)

        sums = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0, "clip_frac": 0.0}
        updates = 0
        orders = storage.epoch_orders(c.epochs, generator)
        for epoch in range(c.epochs):
            epoch_kl = []
            for idx in storage.minibatches(orders[epoch], c.minibatches):
                z = z_all[idx]
                dist = self.actor.distribution(z)
                logp = dist.log_prob(actions[idx]).sum(-1)
                entropy = dist.entropy().sum(-1).mean()
                log_ratio = logp - old_logp[idx]
                ratio = log_ratio.exp()
                a = advantages[idx]
                policy_loss = -torch.min(ratio * a, torch.clamp(ratio, 1 - c.clip, 1 + c.clip) * a).mean()
                v = self.critic(z)
                v_clipped = old_v[idx] + torch.clamp(v - old_v[idx], -c.value_clip, c.value_clip)
                value_loss = torch.max((v - returns[idx]) ** 2, (v_clipped - returns[idx]) ** 2).mean()
                loss = policy_loss + c.value_coef * value_loss - c.entropy_coef * entropy
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self._average_gradients()
                nn.utils.clip_grad_norm_([*self.actor.parameters(), *self.critic.parameters()], c.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    kl = ((ratio - 1) - log_ratio).mean()
                    epoch_kl.append(kl)
                    for name, val in (
                        ("policy_loss", policy_loss), ("value_loss", value_loss), ("entropy", entropy), ("approx_kl", kl),
                        ("clip_frac", ((ratio - 1).abs() > c.clip).float().mean()),
                    ):  # fmt: skip
                        sums[name] += val.detach()
                updates += 1
            # SKRL's rule: one learning-rate step per epoch, from the epoch's mean KL.
            lr = self.schedule.update(float(self.reducer.mean_(torch.stack(epoch_kl).mean())))
            for group in self.optimizer.param_groups:
                group["lr"] = lr
        means = self.reducer.mean_(torch.stack([torch.as_tensor(v, dtype=torch.float64, device=obs.device) for v in sums.values()]))
        stats = dict(zip(sums, (means / updates).tolist()))  # one all-reduce, one host sync
        var_r = returns.var()
        stats["explained_variance"] = float(1 - (returns - old_v).var() / var_r) if var_r > 0 else 0.0
        stats["lr"] = self.schedule.lr
        return stats
