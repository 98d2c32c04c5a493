"""The learner's host synchronisations, counted on the CPU.

On CUDA every tensor-to-Python conversion (bool, float, item, tolist) and every copy from pageable
host memory waits for the GPU, so the update's share of an iteration depends on how many there
are. The CPU runs the same Python, so counting the conversions here counts the syncs there.
"""

import contextlib

import torch

from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.storage import RolloutStorage

CONVERSIONS = ("__bool__", "__float__", "__int__", "__index__", "item", "tolist")


@contextlib.contextmanager
def counting_conversions(optimizer=None):
    """Count conversions in our code; the optimiser's own step is left out (CPU Adam reads each
    step count with item(); the fused CUDA Adam the learner uses there does not)."""
    counts = {name: 0 for name in CONVERSIONS}
    originals = {name: getattr(torch.Tensor, name) for name in CONVERSIONS}
    inside_step = [False]

    def wrap(name):
        def counted(self, *args, **kwargs):
            counts[name] += not inside_step[0]
            return originals[name](self, *args, **kwargs)

        return counted

    step = optimizer.step if optimizer is not None else None

    def uncounted_step(*args, **kwargs):
        inside_step[0] = True
        try:
            return step(*args, **kwargs)
        finally:
            inside_step[0] = False

    for name in CONVERSIONS:
        setattr(torch.Tensor, name, wrap(name))
    if optimizer is not None:
        optimizer.step = uncounted_step
    try:
        yield counts
    finally:
        for name, fn in originals.items():
            setattr(torch.Tensor, name, fn)
        if optimizer is not None:
            del optimizer.step


def filled_storage(cfg, worlds, obs_dim, action_dim, agent):
    st = RolloutStorage(cfg.rollout_steps, worlds, obs_dim, action_dim, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    for t in range(cfg.rollout_steps):
        obs = torch.randn(worlds, obs_dim, generator=g)
        a, logp, v = agent.act(obs)
        st.obs[t], st.actions[t], st.log_probs[t], st.values[t] = obs, a, logp, v
        st.rewards[t] = torch.randn(worlds, generator=g)
    return st


def test_rollout_step_and_update_sync_only_where_they_must():
    cfg = PPOConfig(rollout_steps=8, epochs=3, minibatches=4, actor_hidden=(16,), critic_hidden=(16,))
    agent = PPOAgent(cfg, obs_dim=5, action_dim=2, device=torch.device("cpu"))
    st = filled_storage(cfg, 6, 5, 2, agent)
    with counting_conversions() as counts:
        agent.act(torch.randn(6, 5))
    assert sum(counts.values()) == 0, counts  # a rollout step never waits for the device
    with counting_conversions(agent.optimizer) as counts:
        agent.update(st, torch.zeros(6), bootstrap_truncation=False, generator=torch.Generator().manual_seed(1))
    # One KL read per epoch (the learning-rate rule needs it on the host), the statistics in one
    # tolist, the explained variance: nothing per minibatch.
    assert sum(counts.values()) <= cfg.epochs + 3, counts
