"""The CUDA-graph minibatch step does the eager step's math (GPU only; CI has none, so this runs
on a GPU host: `python tests/test_cuda_graph_update.py`, results in docs/performance.md).

Two comparisons. Against the same optimiser run without capture (capturable Adam, learning rate
in device memory), a replay must give the same numbers: a stale gradient, a missed learning-rate
change or a wrong minibatch would show as differences of the size of an Adam step (1e-4 to 1e-3).
Against the plain eager path (fused Adam with a Python-float rate), the kernels differ in
rounding only; Adam turns those into small differences where a gradient is near zero.
"""

import copy
import dataclasses
import unittest

import torch

from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.storage import RolloutStorage

# unittest, not pytest: a GPU host without pytest runs this file as a script.
needs_cuda = unittest.skipUnless(torch.cuda.is_available(), "CUDA graphs need a CUDA device")
CFG = PPOConfig(rollout_steps=16, epochs=3, minibatches=4, actor_hidden=(64, 32), critic_hidden=(64, 32), cuda_graph=True)
EAGER = dataclasses.replace(CFG, cuda_graph=False)
WORLDS, OBS, ACT = 64, 9, 4
NO_CAPTURE = 10**9


def fill(st: RolloutStorage, agent: PPOAgent, seed: int) -> torch.Tensor:
    """A rollout whose actions and log-probabilities come from the agent itself."""
    g = torch.Generator(device=st.obs.device).manual_seed(seed)
    for t in range(st.steps):
        obs = torch.randn(WORLDS, OBS, generator=g, device=st.obs.device)
        actions, logp, values = agent.act(obs)
        st.obs[t].copy_(obs)
        st.actions[t].copy_(actions)
        st.log_probs[t].copy_(logp)
        st.values[t].copy_(values)
        st.rewards[t].copy_(torch.randn(WORLDS, generator=g, device=st.obs.device))
        st.terminated[t].copy_(torch.rand(WORLDS, generator=g, device=st.obs.device) < 0.05)
    return torch.zeros(WORLDS, device=st.obs.device)


def run_updates(cfg: PPOConfig, start: dict, updates: int, warmup: int = 3, opt_state: dict | None = None, fit_actor_from: int = 0):
    dev = torch.device("cuda")
    torch.manual_seed(123)  # the rollouts' action noise, alike in every run
    agent = PPOAgent(cfg, OBS, ACT, dev)
    agent.load_state_dict(start)
    agent.graph_warmup = warmup
    if opt_state is not None:  # a copy: torch's load_state_dict keeps the given tensors, and the
        agent.load_optimizer(copy.deepcopy(opt_state), 7e-4)  # run would then step another's state
    st = RolloutStorage(cfg.rollout_steps, WORLDS, OBS, ACT, dev)
    stats = []
    for k in range(updates):
        last = fill(st, agent, seed=k)
        stats.append(agent.update(st, last, bootstrap_truncation=False, generator=torch.Generator().manual_seed(k), fit_actor=k >= fit_actor_from))
    torch.cuda.synchronize()
    return agent, stats


def max_differences(a: PPOAgent, b: PPOAgent, sa: list[dict], sb: list[dict]) -> dict:
    diff = {name: (pa - pb).abs().max().item() for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values())}
    diff.update({f"stat/{k}": max(abs(x[k] - y[k]) for x, y in zip(sa, sb)) for k in sa[0]})
    return diff


def check(label: str, diff: dict, tol: float) -> None:
    worst = max(diff, key=diff.get)
    print(f"{label}: largest difference {diff[worst]:.3g} ({worst}); tolerance {tol:g}")
    assert diff[worst] <= tol, diff


@needs_cuda
def test_replay_does_the_uncaptured_steps_math():
    start = PPOAgent(CFG, OBS, ACT, torch.device("cuda")).state_dict()
    plain, sp = run_updates(CFG, start, updates=3, warmup=NO_CAPTURE)
    graphed, sg = run_updates(CFG, start, updates=3)
    assert graphed._flat[2].graphs and not plain._flat[2].graphs  # captured once, replayed after
    check("graph vs the same steps uncaptured", max_differences(plain, graphed, sp, sg), 1e-5)


@needs_cuda
def test_replay_after_a_critic_warmup_with_the_anchor_does_the_uncaptured_steps_math():
    """Captured during the warm-up (the actor's loss weighted 0, the warm-up's rate), replayed
    after it: the replays must read the weight and the rate from device memory, and the anchor's
    means from the batch."""
    cfg = dataclasses.replace(CFG, anchor_coef=0.5, critic_warmup_lr=2e-3)
    start = PPOAgent(cfg, OBS, ACT, torch.device("cuda")).state_dict()
    plain, sp = run_updates(cfg, start, updates=4, warmup=NO_CAPTURE, fit_actor_from=2)
    graphed, sg = run_updates(cfg, start, updates=4, fit_actor_from=2)
    assert graphed._flat[2].graphs
    assert [s["lr"] for s in sg[:2]] == [2e-3, 2e-3] and sg[3]["anchor_kl"] > 0
    check("graph vs uncaptured, critic warm-up then the anchored actor", max_differences(plain, graphed, sp, sg), 1e-5)


@needs_cuda
def test_graph_against_the_plain_eager_path():
    start = PPOAgent(CFG, OBS, ACT, torch.device("cuda")).state_dict()
    eager, se = run_updates(EAGER, start, updates=1)
    graphed, sg = run_updates(CFG, start, updates=1)
    assert graphed.graphed and not eager.graphed
    check("graph vs fused eager Adam, one update", max_differences(eager, graphed, se, sg), 1e-4)


@needs_cuda
def test_graph_after_loading_an_eager_optimizer():
    """Resume across modes: an optimiser saved eagerly (Python-float rate, not capturable)."""
    warm, _ = run_updates(EAGER, PPOAgent(CFG, OBS, ACT, torch.device("cuda")).state_dict(), updates=1)
    start, opt = copy.deepcopy(warm.state_dict()), copy.deepcopy(warm.optimizer.state_dict())
    plain, sp = run_updates(CFG, start, updates=2, warmup=NO_CAPTURE, opt_state=opt)
    graphed, sg = run_updates(CFG, start, updates=2, opt_state=opt)
    check("graph vs uncaptured after loading an eager optimiser", max_differences(plain, graphed, sp, sg), 1e-5)


if __name__ == "__main__":
    failed = 0
    for test in (
        test_replay_does_the_uncaptured_steps_math,
        test_graph_against_the_plain_eager_path,
        test_graph_after_loading_an_eager_optimizer,
    ):
        try:
            test()
        except AssertionError as err:
            failed += 1
            print(f"FAILED {test.__name__}: {err}")
    print("cuda graph update:", "all passed" if not failed else f"{failed} failed")
    raise SystemExit(1 if failed else 0)
