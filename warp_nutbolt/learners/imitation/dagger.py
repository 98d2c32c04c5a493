"""DAgger (Ross et al., 2011): the actor learns an expert's actions on the states its own
actions lead to, not only on the expert's.

Cloning the expert's own episodes (learners/imitation/pretrain.py) gave a policy that drifted off within a few
steps from the paper's start (docs/reproduction.md): off the expert's path it had seen no states, and
with the previous action in its observation it could copy that instead of reading the state. Here
each round plays episodes in which every step's action comes from the expert with probability
beta and from the actor's mean otherwise; every state is labelled with the expert's action, the
labels of all rounds are pooled, and the actor is fitted to the pool (the critic to each round's
discounted returns, so that PPO after it starts with a value to go on). Beta falls to 0, so
the last rounds are the actor's own episodes and their success is the actor's.

The actor that played a beta-0 round is the one fitted after the round before; the fits do not
improve it monotonically (on the nut, docs/reproduction.md). With `keep_best` the learner ends as the actor whose own episodes
succeeded most often (the later one on a tie), not as the last fit, which no round has played.

With `action_noise` every executed action (the expert's or the actor's) gets Gaussian noise of
that standard deviation, while the labels stay the expert's clean actions (DART, Laskey et al.
2017): the pool then holds the states a perturbed policy reaches and how to come back from them.
The imitated policy loses its successes under exploration noise (docs/reproduction.md), and PPO
explores with noise.

The expert must be closed loop on the observation (`act(obs)`, `reset(mask)`): it is asked for
its action in states it did not choose.

A run can be cut between rounds and continued: `on_state` is handed, after every round, all that
the rounds after it depend on (`resume_state`), and `dagger(..., resume=that)` goes on from the next
round as the uncut run would have (the same pool, records, kept actor, learner, random draws and
env arrays). A round is one whole episode per world, so a job's time limit falls inside
one; the rounds before it are kept.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import torch

from warp_nutbolt.io.checkpoint import assign_saved_arrays, saved_arrays
from warp_nutbolt.learners.imitation.pretrain import fit_to_expert, update_normalisers

DEFAULT_BETAS = (0.5, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05)
"""Chance that a step's action is the expert's, per round; 0 after the last."""


def discounted_returns(rewards: torch.Tensor, dones: torch.Tensor, gamma: float) -> torch.Tensor:
    """[T, N] returns-to-go, cut where an episode ends (done at t: nothing after t counts) and at
    the end of the rollout."""
    out = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running * (~dones[t])
        out[t] = running
    return out


def dagger(
    agent,
    env,
    expert,
    rounds: int,
    steps_per_round: int,
    fit_steps: int,
    lr: float,
    batch: int,
    gamma: float,
    generator: torch.Generator,
    betas: tuple[float, ...] = DEFAULT_BETAS,
    on_round: Callable[[dict], None] | None = None,
    keep_best: bool = False,
    action_noise: float = 0.0,
    resume: dict | None = None,
    on_state: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Run `rounds` rounds of `steps_per_round` steps of `env` (auto-resetting); returns one
    record per round (its beta, the share of steps the expert acted, its episodes and their
    success, the fit's losses, and `kept`: whether the agent ends as the actor that played it).
    `resume`: a state `on_state` was handed; the rounds it holds are not played again."""
    dev = env.torch_device
    pool_obs, pool_labels, pool_returns = [], [], []
    records = []
    best, best_state = None, None  # the kept round's record, and the agent's state that played it
    first = 0
    if resume is not None:
        first = len(resume["records"])
        if first > rounds:
            raise ValueError(f"the DAgger state to resume holds {first} rounds; this run has {rounds}")
        records = [dict(r) for r in resume["records"]]
        pool_obs, pool_labels, pool_returns = ([resume["pool"][key].to(dev)] for key in ("obs", "actions", "returns"))
        kept = [r for r in records if r["kept"]]
        best, best_state = (kept[0], resume["kept_agent"]) if kept else (None, None)
        agent.load_state_dict(resume["agent"])
        generator.set_state(resume["generator"])
        assign_saved_arrays(env.state_arrays(), resume["env"])
    for k in range(first, rounds):
        beta = betas[k] if k < len(betas) else 0.0
        start = time.perf_counter()
        playing = copy.deepcopy(agent.state_dict()) if keep_best and beta == 0.0 else None
        obs = env.reset()
        with torch.inference_mode():
            expert.reset()
        obs_t, labels_t, rewards_t, dones_t = [], [], [], []
        expert_steps, episodes, successes = 0, 0, 0
        succeeded = torch.zeros(env.num_worlds, dtype=torch.bool, device=dev)
        for _ in range(steps_per_round):
            label = expert.act(obs)
            own = agent.act_deterministic(obs)
            by_expert = (torch.rand(env.num_worlds, generator=generator) < beta).to(dev)
            expert_steps += int(by_expert.sum())
            obs_t.append(obs.clone())
            labels_t.append(label.clone())
            action = torch.where(by_expert[:, None], label, own)
            if action_noise:
                action = action + action_noise * torch.randn(action.shape, generator=generator).to(dev)
            obs, reward, terminated, truncated, extras = env.step(action.clamp(-1.0, 1.0))
            done = terminated | truncated
            if "success" in extras.metrics:
                succeeded |= extras.metrics["success"] > 0
            episodes += int(done.sum())
            successes += int((succeeded & done).sum())
            succeeded &= ~done
            rewards_t.append(reward.clone())
            dones_t.append(done.clone())
            if bool(done.any()):
                with torch.inference_mode():
                    expert.reset(done)
        round_obs = torch.cat(obs_t)
        round_returns = discounted_returns(torch.stack(rewards_t), torch.stack(dones_t), gamma).reshape(-1)
        update_normalisers(agent, round_obs, round_returns)
        pool_obs.append(round_obs)
        pool_labels.append(torch.cat(labels_t))
        pool_returns.append(round_returns)
        data = {"obs": torch.cat(pool_obs), "actions": torch.cat(pool_labels), "returns": torch.cat(pool_returns)}
        fit = fit_to_expert(agent, data, fit_steps, lr, batch, generator)
        rec = {
            "round": k + 1,
            "beta": beta,
            "expert_step_share": expert_steps / (steps_per_round * env.num_worlds),
            "episodes": episodes,
            "successes": successes,
            "success_rate": successes / episodes if episodes else None,
            "samples": fit["samples"],
            "fit": {"first": fit["first"], "last": fit["last"]},
            "seconds": time.perf_counter() - start,
            "kept": False,
        }
        if playing is not None and episodes and (best is None or rec["success_rate"] >= best["success_rate"]):
            if best is not None:
                best["kept"] = False
            best, best_state = rec, playing
            rec["kept"] = True
        records.append(rec)
        if on_round is not None:
            on_round(rec)
        if on_state is not None:
            on_state(resume_state(agent, env, generator, records, data, best_state))
    if best_state is not None:
        agent.load_state_dict(best_state)
    return records


def resume_state(agent, env, generator: torch.Generator, records: list[dict], pool: dict[str, torch.Tensor], kept_agent: dict | None) -> dict:
    """What `dagger(..., resume=)` continues from after the rounds in `records`: tensors on the
    CPU and plain data, so that a weights-only load reads it."""
    return {
        "records": [dict(r) for r in records],
        "pool": {k: v.detach().cpu() for k, v in pool.items()},
        "kept_agent": None if kept_agent is None else {k: v.detach().cpu().clone() for k, v in kept_agent.items()},
        "agent": {k: v.detach().cpu().clone() for k, v in agent.state_dict().items()},
        "generator": generator.get_state(),
        "env": saved_arrays(env.state_arrays()),
    }
