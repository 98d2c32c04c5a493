"""PPO after imitation: the critic warms up before the actor moves (ppo.critic_warmup_iterations),
and the actor is held near the policy it started from (ppo.anchor_coef, learners/ppo/anchor.py)."""

import dataclasses
import json

import pytest
import torch

from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.anchor import PolicyAnchor
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.storage import RolloutStorage
from warp_nutbolt.learners.ppo.trainer import without_timing
from warp_nutbolt.learners.training import make_trainer

CPU = torch.device("cpu")


def filled_storage(agent: PPOAgent, seed: int) -> RolloutStorage:
    """Eight steps of four worlds acting on random observations for random rewards."""
    st = RolloutStorage(8, 4, 3, 2, CPU)
    g = torch.Generator().manual_seed(seed)
    for t in range(8):
        obs = torch.randn(4, 3, generator=g)
        a, logp, v = agent.act(obs)
        st.obs[t].copy_(obs)
        st.actions[t], st.log_probs[t], st.values[t] = a, logp, v
        st.rewards[t] = torch.randn(4, generator=g)
    return st


def snapshot(module: torch.nn.Module) -> dict:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def small(**kw) -> PPOConfig:
    return PPOConfig(rollout_steps=8, epochs=2, minibatches=2, actor_hidden=(8,), critic_hidden=(8,), **kw)


def test_without_fit_actor_only_the_critic_learns_and_the_rate_holds():
    agent = PPOAgent(small(critic_warmup_lr=3e-3), obs_dim=3, action_dim=2, device=CPU)
    actor, critic, lr = snapshot(agent.actor), snapshot(agent.critic), agent.schedule.lr
    stats = agent.update(filled_storage(agent, 0), torch.zeros(4), False, torch.Generator().manual_seed(1), fit_actor=False)
    assert all(torch.equal(actor[k], v) for k, v in agent.actor.state_dict().items())  # exactly, not nearly
    assert any(not torch.equal(critic[k], v) for k, v in agent.critic.state_dict().items())
    assert agent.schedule.lr == lr and stats["lr"] == 3e-3
    assert agent.optimizer.param_groups[0]["lr"] == 3e-3
    # The next update fits the actor too, at the schedule's rate.
    stats = agent.update(filled_storage(agent, 2), torch.zeros(4), False, torch.Generator().manual_seed(3))
    assert any(not torch.equal(actor[k], v) for k, v in agent.actor.state_dict().items())
    assert stats["approx_kl"] > 0.0


@torch.no_grad()
def test_the_anchor_kl_is_the_closed_form_for_gaussians():
    """Equal spreads sigma, means apart by d: KL = sum d^2 / (2 sigma^2); spreads s0 (anchor)
    and s1: log(s1/s0) + s0^2 / (2 s1^2) - 1/2 per action."""
    agent = PPOAgent(small(init_log_std=-2.0), obs_dim=3, action_dim=2, device=CPU)
    anchor = PolicyAnchor(agent.actor)
    z = torch.randn(5, 3, generator=torch.Generator().manual_seed(0))
    d = torch.tensor([0.03, -0.01])
    agent.actor.mean[-1].bias.add_(d)
    sigma = torch.exp(torch.tensor(-2.0))
    expected = float((d**2).sum() / (2 * sigma**2))
    assert float(anchor.kl_to(anchor.mean(z), agent.actor.distribution(z))) == pytest.approx(expected, rel=1e-5)
    agent.actor.mean[-1].bias.sub_(d)
    agent.actor.log_std.fill_(-1.0)
    s0, s1 = sigma, torch.exp(torch.tensor(-1.0))
    expected = 2 * float(torch.log(s1 / s0) + s0**2 / (2 * s1**2) - 0.5)
    assert float(anchor.kl_to(anchor.mean(z), agent.actor.distribution(z))) == pytest.approx(expected, rel=1e-5)


def mean_drift(anchor_coef: float) -> float:
    """How far six updates on random advantages move the actor's mean from where it started."""
    torch.manual_seed(0)
    agent = PPOAgent(small(init_log_std=-3.0, anchor_coef=anchor_coef, learning_rate=1e-3, kl_threshold=1e9), 3, 2, CPU)
    start = PolicyAnchor(agent.actor)
    probe = torch.randn(256, 3, generator=torch.Generator().manual_seed(9))
    for k in range(6):
        agent.update(filled_storage(agent, 10 + k), torch.zeros(4), False, torch.Generator().manual_seed(k))
    with torch.no_grad():
        return float((agent.actor.mean(agent._normalise(probe)) - start.mean(agent._normalise(probe))).abs().mean())


def test_the_anchor_holds_the_actor_near_where_it_started():
    free, held = mean_drift(0.0), mean_drift(1.0)
    assert free > 0.0
    assert held < free / 3, (held, free)


def point_mass(iterations: int, **ppo) -> TrainConfig:
    cfg = PPOConfig(rollout_steps=10, epochs=2, minibatches=2, actor_hidden=(16,), critic_hidden=(16,), **ppo)
    return TrainConfig(task="point-mass", variant="ppo", worlds=8, iterations=iterations, seed=3, ppo=cfg)


def test_a_run_warms_its_critic_then_resumes_with_its_anchor_exactly(tmp_path):
    """Two warm-up iterations leave the actor as it was built; the anchor (the actor of
    iteration 1) travels in the checkpoint, so a resumed run repeats the straight one."""
    settings = dict(critic_warmup_iterations=2, critic_warmup_lr=2e-3, anchor_coef=0.5)
    built = make_trainer(point_mass(1, **settings), tmp_path / "built")  # built, never run
    actor = snapshot(built.agent.actor)
    straight = make_trainer(point_mass(4, **settings), tmp_path / "straight").run(progress=False)
    assert [r["lr"] for r in straight[:2]] == [2e-3, 2e-3]
    assert all(r["anchor_kl"] == 0.0 for r in straight[:2])  # the actor is the anchor
    assert straight[2]["anchor_kl"] > 0.0 or straight[3]["anchor_kl"] > 0.0

    first = make_trainer(point_mass(2, **settings), tmp_path / "split")
    first.run(progress=False)
    assert all(torch.equal(actor[k], v) for k, v in first.agent.actor.state_dict().items())
    cfg = TrainConfig.from_dict(json.loads((tmp_path / "split" / "config.json").read_text()))
    resumed = make_trainer(dataclasses.replace(cfg, iterations=4), tmp_path / "split", resume=True)
    assert resumed.agent.anchor is not None  # the first update set it; the checkpoint kept it
    assert without_timing(resumed.run(progress=False)) == without_timing(straight[2:])


def test_settings_out_of_range_are_refused():
    from warp_nutbolt.config.errors import ConfigError

    for bad in (dict(critic_warmup_iterations=-1), dict(critic_warmup_lr=0.0), dict(anchor_coef=-0.1)):
        with pytest.raises(ConfigError, match="critic_warmup|anchor_coef"):
            PPOConfig(**bad).check()
