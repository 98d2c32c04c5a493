"""DAgger (learners/imitation/dagger.py): the returns it fits the critic to, the share of steps the expert
acts, and that the actor learns a closed-loop expert's task well enough to do it alone."""

import numpy as np
import torch

from warp_nutbolt.learners.imitation.dagger import dagger, discounted_returns
from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.tasks.point_mass import PointMassEnv

MAX_STEP = 0.1  # PointMassEnv's move per unit action


class GoalSeeker:
    """The point mass's expert: straight at the goal, full speed until one step away."""

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs[:, 4:6] / MAX_STEP).clamp(-1.0, 1.0)

    def reset(self, mask=None) -> None:
        pass


def test_returns_are_cut_where_episodes_end():
    g = np.random.default_rng(0)
    rewards = g.normal(size=(6, 3))
    dones = np.zeros((6, 3), dtype=bool)
    dones[2, 0] = dones[4, 1] = True
    gamma = 0.9
    expected = np.zeros_like(rewards)
    for n in range(3):
        running = 0.0
        for t in range(5, -1, -1):
            running = rewards[t, n] + (0.0 if dones[t, n] else gamma * running)
            expected[t, n] = running
    got = discounted_returns(torch.tensor(rewards), torch.tensor(dones), gamma).numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_the_actor_does_the_experts_task_alone_after_dagger():
    env = PointMassEnv(worlds=128, seed=0, episode_length=50)
    agent = PPOAgent(PPOConfig(actor_hidden=(64, 64), critic_hidden=(64, 64)), env.obs_dim, env.action_dim, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    records = dagger(agent, env, GoalSeeker(), rounds=3, steps_per_round=50, fit_steps=400, lr=3e-3, batch=1024, gamma=0.99, generator=g, betas=(0.5, 0.5))
    first, last = records[0], records[-1]
    # Round 1: each of 128 x 50 steps is the expert's with chance 0.5 (4 sigma: 0.5 +- 0.025).
    assert abs(first["expert_step_share"] - 0.5) < 0.025
    assert last["beta"] == 0.0 and last["expert_step_share"] == 0.0
    assert last["episodes"] == 128  # one 50-step episode per world
    assert last["success_rate"] >= 0.95, records
    assert last["samples"] == 3 * 128 * 50  # the labels of every round are pooled
    # The actor's mean is the expert's action on fresh states (both clipped to the action box).
    obs = env.reset()
    own = agent.act_deterministic(obs).clamp(-1.0, 1.0)
    assert float((own - GoalSeeker().act(obs)).abs().mean()) < 0.1


def test_keep_best_ends_as_the_actor_that_played_the_best_own_round():
    env = PointMassEnv(worlds=64, seed=1, episode_length=50)
    agent = PPOAgent(PPOConfig(actor_hidden=(32,), critic_hidden=(32,)), env.obs_dim, env.action_dim, torch.device("cpu"))
    g = torch.Generator().manual_seed(1)
    after_fit = []  # the agent after each round's fit: round k + 1 is played by after_fit[k]
    records = dagger(
        agent, env, GoalSeeker(), rounds=5, steps_per_round=50, fit_steps=40, lr=3e-3, batch=256, gamma=0.99, generator=g,
        betas=(0.5,), on_round=lambda rec: after_fit.append({k: v.clone() for k, v in agent.state_dict().items()}), keep_best=True,
    )  # fmt: skip
    own = [r for r in records if r["beta"] == 0.0]
    kept = [r for r in records if r["kept"]]
    assert len(own) == 4 and len(kept) == 1
    best = max(r["success_rate"] for r in own)
    assert kept[0]["success_rate"] == best
    assert kept[0]["round"] == max(r["round"] for r in own if r["success_rate"] == best)  # the later one on a tie
    played_by = after_fit[kept[0]["round"] - 2]
    final = agent.state_dict()
    assert all(torch.equal(final[k], played_by[k]) for k in final)
    assert not all(torch.equal(final[k], after_fit[-1][k]) for k in final)  # not the last fit, which no round played


class StandStill:
    """An expert that never moves: whatever moves is the noise."""

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 2)

    def reset(self, mask=None) -> None:
        pass


def test_action_noise_perturbs_the_executed_actions_not_the_labels():
    """With action_noise the executed actions are the chosen ones plus N(0, sigma^2) per component
    (mean and spread of 128 x 20 x 2 draws within 4 sigma of their standard errors), and the labels
    stay the expert's: fitted to them, the actor's mean is the expert's 0."""
    sigma, worlds, steps = 0.2, 128, 20
    env = PointMassEnv(worlds=worlds, seed=2, episode_length=steps)
    agent = PPOAgent(PPOConfig(actor_hidden=(16,), critic_hidden=(16,)), env.obs_dim, env.action_dim, torch.device("cpu"))
    executed = []
    step = env.step
    env.step = lambda action: executed.append(action.clone()) or step(action)
    g = torch.Generator().manual_seed(2)
    dagger(agent, env, StandStill(), rounds=1, steps_per_round=steps, fit_steps=200, lr=3e-3, batch=512, gamma=0.99, generator=g, betas=(1.0,), action_noise=sigma)
    noise = torch.cat(executed).reshape(-1)  # the expert's 0 plus the noise (clipping at 5 sigma: negligible)
    n = noise.numel()
    assert abs(float(noise.mean())) < 4 * sigma / n**0.5
    assert abs(float(noise.std()) - sigma) < 4 * sigma / (2 * n) ** 0.5
    assert float(agent.act_deterministic(env.reset()).abs().max()) < 0.05


def test_a_run_cut_after_a_round_continues_as_the_uncut_one(tmp_path):
    """Resumed from the state saved after round 2 (through a weights-only file, into a fresh
    agent, env and generator, as a new process has them), rounds 3-4 give the uncut run's
    records and actor bit for bit, the kept round included."""
    from warp_nutbolt.io.checkpoint import save_checkpoint
    from warp_nutbolt.learners.training import load_dagger_state

    def setup(seed):
        env = PointMassEnv(worlds=16, seed=3, episode_length=20)
        torch.manual_seed(seed)
        agent = PPOAgent(PPOConfig(actor_hidden=(16,), critic_hidden=(16,)), env.obs_dim, env.action_dim, torch.device("cpu"))
        return env, agent, torch.Generator().manual_seed(seed)

    kw = dict(steps_per_round=20, fit_steps=30, lr=3e-3, batch=128, gamma=0.99, betas=(0.5,), keep_best=True, action_noise=0.05)
    env, agent, g = setup(3)
    states = []
    uncut = dagger(agent, env, GoalSeeker(), rounds=4, generator=g, on_state=states.append, **kw)
    assert [len(s["records"]) for s in states] == [1, 2, 3, 4]
    assert states[1]["pool"]["obs"].shape[0] == 2 * 16 * 20
    save_checkpoint(tmp_path / "state.pt", states[1], keep_previous=False)

    env2, agent2, g2 = setup(99)  # other weights and draws: the state must overwrite them
    cut = dagger(agent2, env2, GoalSeeker(), rounds=4, generator=g2, resume=load_dagger_state(tmp_path / "state.pt"), **kw)
    drop = lambda recs: [{k: v for k, v in r.items() if k != "seconds"} for r in recs]  # noqa: E731
    assert drop(cut) == drop(uncut)
    assert any(r["kept"] for r in uncut)
    for name, value in agent.state_dict().items():
        assert torch.equal(value, agent2.state_dict()[name]), name
