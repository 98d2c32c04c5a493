"""`eval` of a point-mass policy: seeded trials of one episode each, success rate with its interval.

The toy task has no scene to record, so no episode file or Table I: trial i is world i of one
batch seeded `seed` (world i of a PointMassEnv seeded s starts as trial s + i would), the
policy acts deterministically (its mean action), and a trial succeeds when the point comes
within the success radius of its goal at any step, as a nut trial succeeds when the nut reaches
target C at any step.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from warp_nutbolt.evaluation.trials import wilson_interval
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.lineage import lineage_of


def evaluate_point_mass(state: dict, checkpoint: Path, out: Path, trials: int, seed: int, device: str = "cpu", episode_length: int | None = None) -> dict:
    from warp_nutbolt.config.task import VARIANTS
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.tasks.point_mass import PointMassEnv

    cfg = TrainConfig.from_dict(state["config"])
    overrides = dict(cfg.env_overrides) | ({"episode_length": episode_length} if episode_length else {})
    env = PointMassEnv(device=device, worlds=trials, seed=seed, time_input=VARIANTS[cfg.variant].time_input, **overrides)
    agent = PPOAgent(cfg.ppo, env.obs_dim, env.action_dim, env.torch_device)
    agent.load_state_dict(state["agent"])
    obs = env.reset()
    length = env.spec.episode_length
    returns = torch.zeros(trials, device=env.torch_device)
    succeeded = torch.zeros(trials, dtype=torch.bool, device=env.torch_device)
    for _ in range(length):
        with torch.inference_mode():
            actions = agent.act_deterministic(obs, batch_invariant=True)
        obs, reward, _, _, extras = env.step(actions)
        returns += reward
        succeeded |= extras.metrics["success"] > 0
    successes = int(succeeded.sum())
    lo, hi = wilson_interval(successes, trials)
    result = {
        "checkpoint": str(checkpoint), "task": "point-mass", "variant": cfg.variant, "learner": cfg.learner, "seed": seed,
        "episode_length": length, "trials": trials, "successes": successes, "success_rate": successes / trials,
        "success_rate_wilson95": [lo, hi], "return_mean": float(returns.mean()), "separation_time_s": None, "phase": None,
        "lineage": lineage_of(state),
    }  # fmt: skip
    write_text_atomic(Path(out) / "eval.json", json.dumps(result, indent=2) + "\n")
    return result
