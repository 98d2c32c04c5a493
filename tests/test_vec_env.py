"""The learner trains any VecEnv it is handed (learners/ppo/vec_env.py), and both of our envs are one."""

import torch

from warp_nutbolt.learners.ppo.config import LoopConfig, PPOConfig
from warp_nutbolt.learners.ppo.trainer import Trainer
from warp_nutbolt.learners.ppo.vec_env import StepExtras, VecEnv


class TargetActionEnv:
    """A one-step task in plain torch, no Warp: the reward is -(a - target)^2 per action
    dimension, so the best policy's mean is `target`, and every step ends an episode."""

    obs_dim, action_dim, policy_dt = 2, 2, 1.0

    def __init__(self, worlds: int = 64, target: float = 0.5):
        self.num_worlds, self.target = worlds, target
        self.torch_device = torch.device("cpu")
        self.obs = torch.ones(worlds, self.obs_dim)
        self.iterations_seen = []

    def reset(self) -> torch.Tensor:
        return self.obs

    def step(self, actions):
        reward = -((actions.clamp(-1, 1) - self.target) ** 2).sum(dim=1)
        done = torch.ones(self.num_worlds, dtype=torch.bool)
        success = (reward > -0.01).float()
        extras = StepExtras(final_obs=self.obs, reward_terms={"distance": reward}, metrics={"success": success})
        return self.obs, reward, done, torch.zeros_like(done), extras

    def state_arrays(self) -> dict:
        return {}

    def load_state(self, arrays: dict) -> None:
        pass

    def end_iteration(self, episodes: int, success_rate: float | None, sum_over_ranks=None) -> dict:
        self.iterations_seen.append(episodes)
        return {"env_saw_episodes": episodes}


def test_trainer_learns_a_task_it_did_not_build(tmp_path):
    env = TargetActionEnv()
    assert isinstance(env, VecEnv)
    ppo = PPOConfig(rollout_steps=4, epochs=4, minibatches=2, actor_hidden=(16,), critic_hidden=(16,), learning_rate=3e-3, max_lr=1e-2)
    trainer = Trainer(env, ppo, LoopConfig(iterations=60, seed=0), tmp_path, run_record={"task": "target-action"})
    start = trainer.agent.act_deterministic(env.obs)[0].clone()
    records = trainer.run(progress=False)
    end = trainer.agent.act_deterministic(env.obs)[0]
    # The mean starts at 0 (0.5 from the target) and moves to within 0.1 of it.
    assert torch.allclose(start, torch.zeros(2), atol=0.05)
    assert torch.all((end - 0.5).abs() < 0.1), end
    # The env's iteration hook saw every iteration's ended episodes and logged into the record.
    assert env.iterations_seen == [64 * 4] * 60
    assert records[-1]["env_saw_episodes"] == 256 and records[-1]["episodes"] == 256
    assert torch.load(tmp_path / "checkpoints" / "latest.pt", weights_only=False)["config"] == {"task": "target-action"}


def test_our_envs_satisfy_the_contract():
    from warp_nutbolt.tasks.point_mass import PointMassEnv

    env = PointMassEnv(worlds=3, episode_length=4)
    assert isinstance(env, VecEnv)
    obs = env.reset()
    out = env.step(torch.zeros(3, env.action_dim))
    assert isinstance(out[4], StepExtras) and out[4].final_obs.shape == obs.shape
    # The reward's parts sum to the reward.
    torch.testing.assert_close(sum(out[4].reward_terms.values()), out[1])
