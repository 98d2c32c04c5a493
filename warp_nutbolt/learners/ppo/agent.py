"""The PPO learner: act during rollouts, then update from a filled RolloutStorage."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from warp_nutbolt.learners.ppo.anchor import PolicyAnchor
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.cuda_graph import GraphedStep
from warp_nutbolt.learners.ppo.distributed import Reducer
from warp_nutbolt.learners.ppo.gae import compute_gae
from warp_nutbolt.learners.ppo.kl_schedule import KLAdaptiveLR
from warp_nutbolt.learners.ppo.networks import Actor, Critic, RunningNorm, batch_invariant_forward
from warp_nutbolt.learners.ppo.storage import RolloutStorage

STAT_NAMES = ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "anchor_kl")
"""What each minibatch step returns, averaged over the update."""


@dataclass(frozen=True)
class FlatBatch:
    """A rollout flattened to [T x N, ...]: views of the storage, plus the normalised
    observations and advantages written in place each update, so that every update (and a
    captured step) reads the same memory."""

    obs: torch.Tensor
    actions: torch.Tensor
    old_logp: torch.Tensor
    old_v: torch.Tensor
    returns: torch.Tensor
    z: torch.Tensor
    advantages: torch.Tensor
    anchor_mean: torch.Tensor

    @classmethod
    def of(cls, st: RolloutStorage) -> FlatBatch:
        obs = st.obs.flatten(0, 1)
        return cls(
            obs,
            st.actions.flatten(0, 1),
            st.log_probs.flatten(0, 1),
            st.values.flatten(0, 1),
            st.returns.flatten(0, 1),
            torch.empty_like(obs),
            torch.empty_like(st.advantages.flatten(0, 1)),
            torch.empty_like(st.actions.flatten(0, 1)),
        )


class PPOAgent(nn.Module):
    def __init__(self, cfg: PPOConfig, obs_dim: int, action_dim: int, device: torch.device, reducer: Reducer = Reducer()):
        super().__init__()
        self.cfg, self.reducer = cfg, reducer
        self.actor = Actor(obs_dim, action_dim, cfg.actor_hidden, cfg.activation, cfg.init_log_std, cfg.init_action_mean)
        self.critic = Critic(obs_dim, cfg.critic_hidden, cfg.activation)
        self.norm = RunningNorm(obs_dim)
        self.value_norm = RunningNorm(1, clip=float("inf"))
        """Running moments of the value targets (used with `normalize_value`)."""
        self.to(device)
        for p in [*self.parameters(), *self.buffers()]:
            reducer.broadcast_(p.data)  # every rank starts from rank 0's networks
        self._params = [*self.actor.parameters(), *self.critic.parameters()]
        # On CUDA: fused Adam (one kernel per step, not several per tensor), and the minibatch
        # step replayed as a CUDA graph (learners/ppo/cuda_graph.py): the update is launch-bound at these
        # network sizes. A captured Adam must read its learning rate from device memory.
        cuda = torch.device(device).type == "cuda"
        self.graphed = cfg.cuda_graph and cuda and reducer.world_size == 1
        self._adam_mode = {"fused": True if cuda else None, "capturable": self.graphed}
        self.optimizer = torch.optim.Adam(self._params, lr=cfg.learning_rate, **self._adam_mode)
        self.schedule = KLAdaptiveLR(cfg.learning_rate, threshold=cfg.kl_threshold, min_lr=cfg.min_lr, max_lr=cfg.max_lr)
        self._flat: tuple[RolloutStorage, FlatBatch, GraphedStep | None] | None = None
        self.anchor: PolicyAnchor | None = None
        """With `anchor_coef`: the actor as the first update found it (Trainer saves and restores it)."""
        self._actor_weight = torch.ones((), device=device)
        """1, or 0 while the critic warms up; in device memory, as a captured step reads it."""
        self.graph_warmup = 3
        """Eager minibatch steps before the capture (a test sets it past the run: no capture)."""
        self.set_lr(cfg.learning_rate)

    def set_lr(self, lr: float) -> None:
        for group in self.optimizer.param_groups:
            if not self.graphed:
                group["lr"] = float(lr)
            elif isinstance(group["lr"], torch.Tensor):  # in place: a captured graph holds its address
                group["lr"].fill_(lr)
            else:  # first call, or after load_optimizer (which leaves a float)
                group["lr"] = torch.tensor(float(lr), device=self._params[0].device)

    def load_optimizer(self, state: dict, lr: float) -> None:
        """Load an optimiser state (saved in either mode) and set the rate; a graph captured
        before holds the old state's tensors, so the next update captures again."""
        self.optimizer.load_state_dict(state)
        for group in self.optimizer.param_groups:  # this run's mode, whatever the saving run's was
            group.update(self._adam_mode)
            group["lr"] = float(group["lr"])  # set_lr puts it where this mode reads it
        on_device = self._adam_mode["fused"] or self.graphed  # where torch's Adam keeps its step count
        for st in self.optimizer.state.values():
            if "step" in st:
                st["step"] = st["step"].to(self._params[0].device if on_device else "cpu", torch.float32)
        self.schedule.lr = lr
        self.set_lr(lr)
        self._flat = None

    def _normalise(self, obs: torch.Tensor) -> torch.Tensor:
        return self.norm(obs) if self.cfg.normalize_obs else obs

    @torch.inference_mode()
    def act(self, obs: torch.Tensor, update_norm: bool = True):
        """Sample actions; returns (actions, log_probs, values)."""
        if update_norm and self.cfg.normalize_obs and not self.cfg.freeze_obs_norm:
            self.norm.update(obs, self.reducer)
        z = self._normalise(obs)
        dist = self.actor.distribution(z)
        actions = dist.sample()
        return actions, dist.log_prob(actions).sum(-1), self._denormalise_value(self.critic(z))

    def _denormalise_value(self, v: torch.Tensor) -> torch.Tensor:
        """The critic's output in return units."""
        return self.value_norm.inverse(v) if self.cfg.normalize_value else v

    def _average_gradients(self) -> None:
        """All ranks step with the mean gradient (one flat all-reduce)."""
        if self.reducer.world_size == 1:
            return
        params = [p for p in self._params if p.grad is not None]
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
        return self._denormalise_value(self.critic(self._normalise(obs)))

    def _flat_batch(self, storage: RolloutStorage) -> tuple[FlatBatch, GraphedStep | None]:
        """The storage's flat views and static buffers, kept while the storage is the same one
        (a captured step reads their addresses)."""
        if self._flat is None or self._flat[0] is not storage:
            batch = FlatBatch.of(storage)
            graphed = GraphedStep(lambda idx: self._minibatch_step(batch, idx), self.graph_warmup) if self.graphed else None
            self._flat = (storage, batch, graphed)
        return self._flat[1], self._flat[2]

    def _minibatch_step(self, b: FlatBatch, idx: torch.Tensor) -> torch.Tensor:
        """One clipped-surrogate step on the transitions `idx`; returns STAT_NAMES' values."""
        c = self.cfg
        z = b.z[idx]
        dist = self.actor.distribution(z)
        logp = dist.log_prob(b.actions[idx]).sum(-1)
        entropy = dist.entropy().sum(-1).mean()
        log_ratio = logp - b.old_logp[idx]
        ratio = log_ratio.exp()
        a = b.advantages[idx]
        policy_loss = -torch.min(ratio * a, torch.clamp(ratio, 1 - c.clip, 1 + c.clip) * a).mean()
        v = self.critic(z)
        old_v, returns = b.old_v[idx], b.returns[idx]
        if c.value_clip > 0:
            v_clipped = old_v + torch.clamp(v - old_v, -c.value_clip, c.value_clip)
            value_loss = torch.max((v - returns) ** 2, (v_clipped - returns) ** 2).mean()
        else:
            value_loss = ((v - returns) ** 2).mean()
        actor_loss = policy_loss - c.entropy_coef * entropy
        if c.anchor_coef > 0:
            anchor_kl = self.anchor.kl_to(b.anchor_mean[idx], dist)
            actor_loss = actor_loss + c.anchor_coef * anchor_kl
        else:
            anchor_kl = torch.zeros((), device=z.device)
        # Weighted 0 while the critic warms up: from a fresh Adam the actor's step is then exactly 0.
        loss = self._actor_weight * actor_loss + c.value_coef * value_loss
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self._average_gradients()
        nn.utils.clip_grad_norm_(self._params, c.max_grad_norm)
        self.optimizer.step()
        with torch.no_grad():
            kl = ((ratio - 1) - log_ratio).mean()
            clip_frac = ((ratio - 1).abs() > c.clip).float().mean()
            return torch.stack([policy_loss.detach(), value_loss.detach(), entropy.detach(), kl, clip_frac, anchor_kl.detach()])

    def update(
        self,
        storage: RolloutStorage,
        last_values: torch.Tensor,
        bootstrap_truncation: bool,
        generator: torch.Generator,
        fit_actor: bool = True,
    ) -> dict:
        """GAE, then `epochs` x `minibatches` clipped-surrogate steps; returns the update's
        statistics. Without `fit_actor` only the critic learns (at `critic_warmup_lr`) and the
        KL schedule holds its rate."""
        c = self.cfg
        if c.anchor_coef > 0 and self.anchor is None:
            self.anchor = PolicyAnchor(self.actor)
        self._actor_weight.fill_(1.0 if fit_actor else 0.0)
        self.set_lr(self.schedule.lr if fit_actor else c.critic_warmup_lr)
        adv, ret = compute_gae(
            storage.rewards, storage.values, storage.terminated, storage.truncated,
            storage.final_values, last_values, c.gamma, c.lam, bootstrap_truncation,
        )  # fmt: skip
        storage.advantages.copy_(adv)
        storage.returns.copy_(ret)
        batch, graphed = self._flat_batch(storage)
        advantages = storage.advantages.flatten(0, 1)
        # Normalised by the moments of every rank's batch, so all ranks scale alike.
        m = self.reducer.sum_(
            torch.stack(
                [torch.tensor(float(advantages.numel()), device=advantages.device), advantages.sum(), (advantages**2).sum()]
            )
        )
        mean = m[1] / m[0]
        std = torch.sqrt(torch.clamp((m[2] - m[0] * mean**2) / (m[0] - 1), min=0.0))
        batch.advantages.copy_((advantages - mean) / (std + 1e-8))
        batch.z.copy_(self._normalise(batch.obs))
        if c.anchor_coef > 0:
            batch.anchor_mean.copy_(self.anchor.mean(batch.z))

        returns, old_v = batch.returns, batch.old_v
        var_r = returns.var()
        explained_variance = float(1 - (returns - old_v).var() / var_r) if var_r > 0 else 0.0
        if c.normalize_value:
            # The critic learns the targets in the scale of their running moments; its outputs
            # are mapped back in `act` and `value`. Rescaled in place: a captured step reads
            # these buffers.
            self.value_norm.update(returns.reshape(-1, 1), self.reducer)
            returns.copy_(self.value_norm(returns.reshape(-1, 1)).reshape(-1))
            old_v.copy_(self.value_norm(old_v.reshape(-1, 1)).reshape(-1))

        step = graphed or (lambda idx: self._minibatch_step(batch, idx))
        sums = torch.zeros(len(STAT_NAMES), device=batch.z.device)
        updates = 0
        orders = storage.epoch_orders(c.epochs, generator)
        for epoch in range(c.epochs):
            epoch_sums, count = torch.zeros_like(sums), 0
            for idx in storage.minibatches(orders[epoch], c.minibatches):
                stats = step(idx)  # out of place below: a graph's stats are overwritten next replay
                epoch_sums, count = epoch_sums + stats, count + 1
            sums, updates = sums + epoch_sums, updates + count
            # SKRL's rule: one learning-rate step per epoch, from the epoch's mean KL.
            if fit_actor:
                self.set_lr(self.schedule.update(float(self.reducer.mean_(epoch_sums[STAT_NAMES.index("approx_kl")] / count))))
        means = self.reducer.mean_(sums.to(torch.float64))
        stats = dict(zip(STAT_NAMES, (means / updates).tolist()))  # one all-reduce, one host sync
        stats["explained_variance"] = explained_variance
        stats["lr"] = self.schedule.lr if fit_actor else c.critic_warmup_lr
        return stats
