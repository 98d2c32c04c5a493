"""The CUDA-graph minibatch step does the eager step's math (GPU only; CI has none, so this runs
on the device machine: `python tests/test_cuda_graph_update.py`, results in docs/performance.md)."""

import copy
import dataclasses
import math
import unittest

import torch

from warp_nutbolt.ppo.agent import PPOAgent
from warp_nutbolt.ppo.config import PPOConfig
from warp_nutbolt.ppo.storage import RolloutStorage

# unittest, not pytest: the device machine runs this file as a script, without pytest.
needs_cuda = unittest.skipUnless(torch.cuda.is_available(), "CUDA graphs need a CUDA device")
CFG = PPOConfig(rollout_steps=16, epochs=3, minibatches=4, actor_hidden=(64, 32), critic_hidden=(64, 32))
WORLDS, OBS, ACT = 64, 9, 4


def fill(st: RolloutStorage, agent: PPOAgent, seed: int) -> torch.Tensor:
    g = torch.Generator(device=st.obs.device).manual_seed(seed)
    for t in range(st.steps):
        obs = torch.randn(WORLDS, OBS, generator=g, device=st.obs.device)
        st.obs[t].copy_(obs)
        st.actions[t].copy_(torch.randn(WORLDS, ACT, generator=g, device=st.obs.device))
        st.log_probs[t].copy_(-torch.rand(WORLDS, generator=g, device=st.obs.device) * 5)
        st.values[t].copy_(agent.value(obs))
        st.rewards[t].copy_(torch.randn(WORLDS, generator=g, device=st.obs.device))
        st.terminated[t].copy_(torch.rand(WORLDS, generator=g, device=st.obs.device) < 0.05)
    return torch.zeros(WORLDS, device=st.obs.device)


def run_updates(cfg: PPOConfig, start: dict, updates: int, opt_state: dict | None = None) -> tuple[PPOAgent, list[dict]]:
    dev = torch.device("cuda")
    agent = PPOAgent(cfg, OBS, ACT, dev)
    agent.load_state_dict(start)
    if opt_state is not None:
        agent.load_optimizer(opt_state, 7e-4)
    st = RolloutStorage(cfg.rollout_steps, WORLDS, OBS, ACT, dev)
    stats = []
    for k in range(updates):
        last = fill(st, agent, seed=k)
        stats.append(agent.update(st, last, bootstrap_truncation=False, generator=torch.Generator().manual_seed(k)))
    torch.cuda.synchronize()
    return agent, stats


def assert_same(a: PPOAgent, b: PPOAgent, sa: list[dict], sb: list[dict]) -> None:
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.allclose(pa, pb, rtol=1e-4, atol=1e-6), (name, (pa - pb).abs().max().item())
    for x, y in zip(sa, sb):
        for k in x:
            assert math.isclose(x[k], y[k], rel_tol=1e-4, abs_tol=1e-7), (k, x[k], y[k])


@needs_cuda
def test_graphed_update_matches_eager():
    torch.manual_seed(0)
    start = PPOAgent(CFG, OBS, ACT, torch.device("cuda")).state_dict()
    eager, se = run_updates(dataclasses.replace(CFG, cuda_graph=False), start, updates=3)
    graphed, sg = run_updates(CFG, start, updates=3)
    assert graphed.graphed and not eager.graphed
    assert len(graphed._flat[2].graphs) == 1  # captured once, replayed in the later updates
    assert_same(eager, graphed, se, sg)


@needs_cuda
def test_graphed_update_after_loading_an_eager_optimizer():
    """Resume across modes: an optimiser saved eagerly (float lr, no capturable) drives a graph."""
    torch.manual_seed(1)
    eager_cfg = dataclasses.replace(CFG, cuda_graph=False)
    warm, _ = run_updates(eager_cfg, PPOAgent(CFG, OBS, ACT, torch.device("cuda")).state_dict(), updates=1)
    start, opt = copy.deepcopy(warm.state_dict()), copy.deepcopy(warm.optimizer.state_dict())
    a, sa = run_updates(eager_cfg, start, updates=2, opt_state=opt)
    b, sb = run_updates(CFG, start, updates=2, opt_state=opt)
    assert_same(a, b, sa, sb)


if __name__ == "__main__":
    test_graphed_update_matches_eager()
    test_graphed_update_after_loading_an_eager_optimizer()
    print("cuda graph update: both tests passed")
