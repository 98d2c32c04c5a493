"""Behaviour cloning before PPO fits the actor's mean to the given actions and the critic to the
given returns (in return units through the value normaliser)."""

import torch

from warp_nutbolt.learners.imitation.pretrain import pretrain_from_expert
from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.config import PPOConfig


def test_cloning_fits_actions_and_returns():
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(2048, 5, generator=g) * 3.0 + 1.0
    w = torch.randn(5, 2, generator=g)
    actions = torch.tanh(obs @ w * 0.3)
    returns = 500.0 + 100.0 * obs[:, 0]  # a scale the critic only reaches through the normaliser
    agent = PPOAgent(PPOConfig(actor_hidden=(64, 64), critic_hidden=(64, 64)), 5, 2, torch.device("cpu"))
    stats = pretrain_from_expert(agent, {"obs": obs, "actions": actions, "returns": returns}, steps=600, lr=3e-3, batch=512, generator=g)
    assert stats["last"]["bc_loss"] < 0.1 * stats["first"]["bc_loss"]
    mean = agent.act_deterministic(obs)
    assert float(((mean - actions) ** 2).mean()) < 0.01
    value = agent.value(obs)
    assert float((value - returns).abs().mean()) < 0.1 * float(returns.std())
