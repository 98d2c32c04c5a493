"""Where a training run is composed: its env is built from the run's configuration and handed to
the learner (learners/ppo/trainer.py), which knows it only as a VecEnv (learners/ppo/vec_env.py). The optional
behaviour cloning from the scripted expert runs here too, before the first PPO iteration: the
expert is the task's, not the learner's."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.config.task import VARIANTS
from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.checkpoint import save_checkpoint
from warp_nutbolt.io.lineage import lineage_of, run_lineage
from warp_nutbolt.learners.ppo.distributed import from_environment
from warp_nutbolt.learners.ppo.trainer import Trainer

DAGGER_STATE = "dagger_state.pt"
"""In a run's directory while its DAgger rounds are unfinished: the state after the last whole
round (learners/imitation/dagger.py), which `train --resume` continues from; removed once the imitated policy's
checkpoint is written."""


def load_dagger_state(path: Path) -> dict:
    """A DAGGER_STATE file (tensors and plain data only), or ConfigError naming the fix."""
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError, ... by cause
        raise ConfigError(f"{path}: unreadable DAgger state ({type(err).__name__}); delete it to play the rounds again from the first") from None


def build_env(cfg: TrainConfig, device: str | None = None, rank: int = 0):
    """The run's env. Rank r's worlds are seeded seed + r x worlds + w: the worlds of a single
    process with all ranks' worlds, and never another rank's."""
    device, seed = device or cfg.device, cfg.seed + rank * cfg.worlds
    if cfg.task == "point-mass":
        from warp_nutbolt.tasks.point_mass import PointMassEnv

        return PointMassEnv(device=device, worlds=cfg.worlds, seed=seed, time_input=VARIANTS[cfg.variant].time_input, **cfg.env_overrides)
    from warp_nutbolt.tasks.make_env import make_env

    return make_env(device=device, worlds=cfg.worlds, variant=cfg.variant, thread=cfg.thread, seed=seed, **cfg.env_overrides)


def config_record(cfg: TrainConfig, env) -> dict:
    """config.json: the settings as given (what --resume rebuilds from) and, under "resolved",
    every field of the env's config they resolved to, defaults included."""
    record = cfg.to_dict()
    if hasattr(env, "sim_cfg"):
        record["resolved"] = {"sim": dataclasses.asdict(env.sim_cfg), "task": dataclasses.asdict(env.task_cfg)}
    return record


def make_trainer(cfg: TrainConfig, out: Path, resume: bool = False) -> Trainer:
    """The env and the learner of one run (one rank of it under torchrun). A new run writes
    out/config.json and, where configured, clones the expert first; a resumed one continues
    from out/checkpoints/latest.pt."""
    reducer, device = from_environment(cfg.device)
    env = build_env(cfg, device, reducer.rank)
    trainer = Trainer(env, cfg.ppo, cfg.loop(), out, cfg.to_dict(), reducer=reducer, resume=resume, lineage=run_lineage(cfg.to_dict()))
    if not resume:
        record = config_record(cfg, env)
        if cfg.init_from is not None:
            record["init_from_source"] = start_from(trainer, Path(cfg.init_from), cfg.init_from_log_std)
            trainer.lineage_start = run_lineage(cfg.to_dict(), parent=record["init_from_source"]["lineage"])
        if reducer.rank == 0:
            write_text_atomic(Path(out) / "config.json", json.dumps(record, indent=2) + "\n")
        started = time.perf_counter()
        if cfg.pretrain_expert_episodes:
            pretrain(trainer, cfg)
        if cfg.dagger_rounds:
            imitate_expert(trainer, cfg)
        trainer.train_seconds += time.perf_counter() - started
        if cfg.stagger_episodes:
            trainer.obs = env.stagger_episodes(np.random.default_rng([cfg.seed, reducer.rank]))
    elif cfg.stagger_episodes and trainer.worlds_restarted:
        # A portable checkpoint restarts every world at once; left so, every episode of the rest
        # of the run would end in the same iteration, the lock-step the stagger exists to break.
        trainer.obs = env.stagger_episodes(np.random.default_rng([cfg.seed, reducer.rank, trainer.iteration]))
    return trainer


def start_from(trainer: Trainer, checkpoint: Path, log_std: float | None = None) -> dict:
    """Load an earlier run's learner into this one (TrainConfig.init_from); what it was, for
    config.json: its variant, iteration and transitions, so that a run's total can be counted."""
    from warp_nutbolt.config.sim import ConfigError
    from warp_nutbolt.io.checkpoint import load_checkpoint, policy_observation_size

    state = load_checkpoint(checkpoint)
    saved = policy_observation_size(state)
    if saved != trainer.env.obs_dim:
        raise ConfigError(f"--init-from {checkpoint}: its policy observes {saved} values, this run's {trainer.env.obs_dim}; start from a run of a variant with the same observation")
    try:
        trainer.agent.load_state_dict(state["agent"])
    except RuntimeError as err:  # torch names every mismatched tensor
        raise ConfigError(f"--init-from {checkpoint}: its networks differ from this run's ppo settings ({str(err).splitlines()[0]}); give the same actor_hidden / critic_hidden") from None
    if log_std is not None:
        import torch

        with torch.no_grad():
            trainer.agent.actor.log_std.fill_(log_std)
    return {
        "checkpoint": str(checkpoint),
        "variant": state.get("config", {}).get("variant"),
        "iteration": int(state.get("iteration", 0)),
        "transitions": int(state.get("transitions", 0)),
        "lineage": lineage_of(state),
    }


def pretrain(trainer: Trainer, cfg: TrainConfig) -> None:
    """Behaviour cloning from the expert (learners/imitation/pretrain.py); every rank clones the same data."""
    from warp_nutbolt.experts.rollout import expert_dataset, play_expert
    from warp_nutbolt.learners.imitation.pretrain import pretrain_from_expert

    env = trainer.env
    start = time.perf_counter()
    rollout = play_expert(env.sim_cfg, env.task_cfg, cfg.pretrain_expert_episodes, cfg.pretrain_action_noise, cfg.seed)
    data = expert_dataset(rollout, cfg.ppo.gamma, trainer.device)
    stats = pretrain_from_expert(trainer.agent, data, cfg.pretrain_steps, cfg.pretrain_lr, cfg.pretrain_batch, trainer.generator)
    stats["seconds"] = time.perf_counter() - start
    if trainer.rank == 0:
        write_text_atomic(trainer.out / "pretrain.json", json.dumps(stats, indent=2) + "\n")


def imitate_expert(trainer: Trainer, cfg: TrainConfig) -> None:
    """DAgger from the scripted expert (learners/imitation/dagger.py; its orbit aimed from where the tool is, so
    that its action is a function of the observation) in episodes from the paper's start, then
    the iteration-0 checkpoint: the imitated policy, which PPO goes on from. Its env steps count
    as the run's transitions. dagger.json holds one record per round, rewritten after each."""
    from warp_nutbolt.experts.rollout import paper_start_task
    from warp_nutbolt.experts.unscrew_expert import ExpertPlan, PushUnscrewExpert
    from warp_nutbolt.learners.imitation.dagger import dagger
    from warp_nutbolt.tasks.unscrew import UnscrewEnv

    env = trainer.env
    tc = paper_start_task(env.task_cfg, auto_reset=True)
    play = UnscrewEnv(dataclasses.replace(env.sim_cfg, worlds=cfg.dagger_worlds), tc)
    state_path = trainer.out / DAGGER_STATE
    resume = load_dagger_state(state_path) if state_path.is_file() else None
    records = [] if resume is None else list(resume["records"])
    if resume is not None:
        print(f"warp-nutbolt: continuing DAgger after round {len(records)} of {cfg.dagger_rounds} ({state_path})", flush=True)

    def log(rec: dict) -> None:
        records.append(rec)
        if trainer.rank == 0:
            write_text_atomic(trainer.out / "dagger.json", json.dumps({"betas": list(cfg.dagger_betas), "worlds": cfg.dagger_worlds, "keep": "best" if cfg.dagger_keep_best else "last", "expert": "smooth" if cfg.dagger_smooth_expert else "step", "action_noise": cfg.dagger_action_noise, "rounds": records}, indent=2) + "\n")
        print(f"warp-nutbolt: DAgger round {rec['round']}/{cfg.dagger_rounds}: beta {rec['beta']:.2f}, {rec['successes']}/{rec['episodes']} episodes succeeded, fit loss {rec['fit']['last']['bc_loss']:.4f}", flush=True)

    def save_state(state: dict) -> None:
        save_checkpoint(state_path, state, keep_previous=False)

    dagger(
        trainer.agent, play, PushUnscrewExpert(play, ExpertPlan(orbit_from_tool=True, smooth_alignment=cfg.dagger_smooth_expert)), cfg.dagger_rounds, tc.episode_length, cfg.pretrain_steps,
        cfg.pretrain_lr, cfg.pretrain_batch, cfg.ppo.gamma, trainer.generator, cfg.dagger_betas, log, cfg.dagger_keep_best, cfg.dagger_action_noise,
        resume=resume, on_state=save_state,
    )  # fmt: skip
    trainer.transitions += cfg.dagger_rounds * tc.episode_length * cfg.dagger_worlds
    trainer.save_latest()
    state_path.unlink(missing_ok=True)  # the checkpoint holds all the rounds gave
