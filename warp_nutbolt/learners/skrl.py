"""skrl's PPO, the paper's learner, trained on our env through skrl's own Gymnasium wrapper.

A reference for our PPO (learners/ppo/) that no one here wrote. The env is our Gymnasium vector env
(tasks/gymnasium_env.py) wrapped by `skrl.envs.wrappers.torch.wrap_env(..., "gymnasium")`; the agent
is skrl's `PPO` with the paper's set-up: separate actor and critic MLPs (the same sizes and
initialisation as ours: our `Actor` and `Critic` modules inside skrl `Model`s), a KL-adaptive
learning rate (`KLAdaptiveLR`), running standard scalers for observations and values. The
settings come from the run's PPOConfig, so both learners read one config.

The loop is skrl's `SequentialTrainer` loop written out (act, step, record_transition,
post_interaction), for two reasons: the run directory must be ours (config.json, metrics.jsonl,
tb/, checkpoints/ that `eval`, `record`, `view` and `table` read unchanged), and the time limit
must mean what the variant says. skrl's PPO, left to itself, differs from ours there twice:

- Without `time_limit_bootstrap` its GAE stops only at `terminated`, so at a truncation the
  advantage runs on into the next episode (our learner, and the paper's text for every variant
  but PEB, end the episode at the limit).
- With it, it bootstraps from `next_observations`, which under same-step autoreset is the next
  episode's first observation, not the last one of the episode that ended (a known skrl behaviour, reported upstream).

`time_limits="ours"` (the default) passes the limit as an ending for the non-bootstrapping
variants and the final observation for PEB's bootstrap, so that the two learners differ only in
their own code; `time_limits="skrl"` passes the env's signals as they come, skrl's behaviour.

Checkpoints hold the policy in our PPOAgent layout (actor, critic, observation and value
normalisers copied over), so `eval --checkpoint` needs nothing skrl-specific; skrl's own state
(optimiser, scalers) is beside it under "skrl". `--resume` is not supported for this learner.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from pathlib import Path

import torch

from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.checkpoint import save_checkpoint
from warp_nutbolt.learners.ppo.networks import Actor, Critic

SKRL_VERSION = "2.1.1"


def _models(cfg: TrainConfig, obs_space, action_space, device):
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model

    ppo = cfg.ppo

    class Policy(GaussianMixin, Model):
        def __init__(self):
            Model.__init__(self, observation_space=obs_space, action_space=action_space, device=device)
            GaussianMixin.__init__(self, clip_actions=False, clip_log_std=False, reduction="sum")
            self.actor = Actor(obs_space.shape[0], action_space.shape[0], ppo.actor_hidden, ppo.activation, ppo.init_log_std, ppo.init_action_mean)

        def compute(self, inputs, role=""):
            return self.actor.mean(inputs["observations"]), {"log_std": self.actor.log_std}

    class Value(DeterministicMixin, Model):
        def __init__(self):
            Model.__init__(self, observation_space=obs_space, action_space=action_space, device=device)
            DeterministicMixin.__init__(self, clip_actions=False)
            self.critic = Critic(obs_space.shape[0], ppo.critic_hidden, ppo.activation)

        def compute(self, inputs, role=""):
            return self.critic(inputs["observations"]).unsqueeze(-1), {}

    return {"policy": Policy().to(device), "value": Value().to(device)}


def _agent(cfg: TrainConfig, env, out: Path):
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.resources.preprocessors.torch import RunningStandardScaler
    from skrl.resources.schedulers.torch import KLAdaptiveLR

    ppo, device = cfg.ppo, env.device
    models = _models(cfg, env.observation_space, env.action_space, device)
    memory = RandomMemory(memory_size=ppo.rollout_steps, num_envs=env.num_envs, device=device)
    agent_cfg = PPO_CFG(
        rollouts=ppo.rollout_steps,
        learning_epochs=ppo.epochs,
        mini_batches=ppo.minibatches,
        discount_factor=ppo.gamma,
        gae_lambda=ppo.lam,
        learning_rate=ppo.learning_rate,
        learning_rate_scheduler=KLAdaptiveLR,
        learning_rate_scheduler_kwargs={"kl_threshold": ppo.kl_threshold, "min_lr": ppo.min_lr, "max_lr": ppo.max_lr},
        observation_preprocessor=RunningStandardScaler if ppo.normalize_obs else None,
        observation_preprocessor_kwargs={"size": env.observation_space, "device": device},
        value_preprocessor=RunningStandardScaler if ppo.normalize_value else None,
        value_preprocessor_kwargs={"size": 1, "device": device},
        grad_norm_clip=ppo.max_grad_norm,
        ratio_clip=ppo.clip,
        value_clip=ppo.value_clip,
        entropy_loss_scale=ppo.entropy_coef,
        value_loss_scale=ppo.value_coef,
        time_limit_bootstrap=cfg.bootstrap_truncation,
        experiment={"directory": str(out / "skrl"), "write_interval": 0, "checkpoint_interval": 0},
    )
    agent = PPO(models=models, memory=memory, cfg=agent_cfg, observation_space=env.observation_space, action_space=env.action_space, device=device)
    agent.init()
    return agent


def export_policy(agent, ours) -> dict:
    """skrl's policy, critic and scalers copied into `ours` (a CPU PPOAgent of the run's config);
    its state dict, which eval reads as its own."""
    ours.actor.load_state_dict(agent.policy.actor.state_dict())
    ours.critic.load_state_dict(agent.value.critic.state_dict())
    for norm, scaler in ((ours.norm, agent._observation_preprocessor), (ours.value_norm, agent._value_preprocessor)):
        if hasattr(scaler, "running_mean"):
            norm.mean.copy_(scaler.running_mean.double().reshape(norm.mean.shape).cpu())
            norm.var.copy_(scaler.running_variance.double().reshape(norm.var.shape).cpu())
            norm.count.copy_(scaler.current_count.double().reshape(()).cpu())
    return ours.state_dict()


TIME_LIMITS = ("ours", "skrl")


def train_skrl(cfg: TrainConfig, out: Path, progress: bool = True, time_limits: str = "ours") -> list[dict]:
    """Train skrl's PPO for cfg.iterations rollouts of cfg.ppo.rollout_steps steps; write our run
    directory; return the per-iteration records (as metrics.jsonl holds them)."""
    from skrl.envs.wrappers.torch import wrap_env
    from tqdm import tqdm

    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.learners.ppo.trainer import EpisodeTracker, iteration_record, open_tensorboard, write_scalars
    from warp_nutbolt.tasks.gymnasium_env import WarpNutboltVectorEnv

    if time_limits not in TIME_LIMITS:
        raise ValueError(f"time_limits={time_limits!r}; allowed: {', '.join(TIME_LIMITS)}")
    out = Path(out)
    torch.manual_seed(cfg.seed)
    vec = WarpNutboltVectorEnv(num_envs=cfg.worlds, device=cfg.device, task=cfg.task, variant=cfg.variant, thread=cfg.thread, seed=cfg.seed, **cfg.env_overrides)
    env = wrap_env(vec, wrapper="gymnasium", verbose=False)
    agent = _agent(cfg, env, out)
    exported = PPOAgent(cfg.ppo, vec.env.obs_dim, vec.env.action_dim, torch.device("cpu"))
    record = {**cfg.to_dict(), "skrl": {"version": SKRL_VERSION, "time_limits": time_limits}}
    write_text_atomic(out / "config.json", json.dumps(record, indent=2) + "\n")
    writer = open_tensorboard(out)
    tracker = EpisodeTracker(cfg.worlds, vec.device)
    steps, total = cfg.ppo.rollout_steps, cfg.iterations * cfg.ppo.rollout_steps
    obs, _ = env.reset()
    records, transitions, best = [], 0, -math.inf
    agent.enable_training_mode(True)
    bar = tqdm(total=cfg.iterations, disable=not progress, unit="it", desc=f"train {cfg.variant} (skrl)")
    with open(out / "metrics.jsonl", "w") as log, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # skrl's wrapper copy-constructs our tensors
        for iteration in range(1, cfg.iterations + 1):
            start = time.perf_counter()
            tracker.clear_totals()
            reward_sum = torch.zeros((), device=vec.device)  # summed on device: no host sync per step
            for t in range(steps):
                timestep = (iteration - 1) * steps + t
                with torch.no_grad():
                    actions, _ = agent.act(obs, None, timestep=timestep, timesteps=total)
                    next_obs, rewards, terminated, truncated, infos = env.step(actions)
                    done = (terminated | truncated).view(-1)
                    seen_next, seen_terminated, seen_truncated = next_obs, terminated, truncated
                    if time_limits == "ours":
                        seen_next = torch.where(infos["_final_obs"].view(-1, 1), infos["final_obs"], next_obs)
                        if not cfg.bootstrap_truncation:  # the limit ends the episode: no value beyond it
                            seen_terminated, seen_truncated = terminated | truncated, torch.zeros_like(truncated)
                    agent.record_transition(
                        observations=obs, states=None, actions=actions, rewards=rewards, next_observations=seen_next, next_states=None,
                        terminated=seen_terminated, truncated=seen_truncated, infos=infos, timestep=timestep, timesteps=total,
                    )  # fmt: skip
                metrics = infos.get("metrics", {})
                tracker.record(rewards.view(-1), done, metrics.get("success"), metrics.get("separated"))
                reward_sum += rewards.sum()
                if t == steps - 1:
                    rollout_s = time.perf_counter() - start
                agent.post_interaction(timestep=timestep, timesteps=total)  # the update, after the last step
                obs = next_obs
            wall = time.perf_counter() - start
            batch = steps * cfg.worlds
            transitions += batch
            totals = {k: float(v) for k, v in tracker.totals.items()}
            rec = {
                **iteration_record(iteration, transitions, batch, wall, rollout_s, totals, vec.env.policy_dt),
                "reward_mean": float(reward_sum) / batch,
                **_losses(agent),
            }
            rec.update(vec.env.end_iteration(rec["episodes"], rec["success_rate"]))
            records.append(rec)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            write_scalars(writer, rec, transitions)
            state = {"config": cfg.to_dict(), "iteration": iteration, "transitions": transitions,
                     "agent": export_policy(agent, exported), "skrl": _skrl_state(agent)}  # fmt: skip
            if rec["episode_return_mean"] is not None and rec["episode_return_mean"] > best:
                best = rec["episode_return_mean"]
                save_checkpoint(out / "checkpoints" / "best.pt", state, keep_previous=False)
            save_checkpoint(out / "checkpoints" / "latest.pt", state)
            bar.update(1)
    bar.close()
    if writer is not None:
        writer.close()
    return records


def _losses(agent) -> dict:
    """The update's numbers skrl tracked in this iteration (then cleared), under our names."""
    tracked = {k: (sum(v) / len(v) if v else None) for k, v in agent.tracking_data.items()}
    agent.tracking_data.clear()
    names = {"lr": "Learning / Learning rate", "value_loss": "Loss / Value loss", "policy_loss": "Loss / Policy loss", "entropy": "Loss / Entropy loss"}
    return {ours: tracked.get(theirs) for ours, theirs in names.items()}


def _skrl_state(agent) -> dict:
    """skrl's own modules (optimiser, scalers) as tensors and plain data, for inspection."""
    state = {}
    for name, module in agent.checkpoint_modules.items():
        if hasattr(module, "state_dict"):
            state[name] = module.state_dict()
    return state
