"""A training run's configuration: the task, the env and the learner's settings together, as
config.json holds them; variants are presets, not branches. The learner (learners/ppo/) sees only its
part (PPOConfig, LoopConfig); learners/training.py builds the env from the rest."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.config.task import VARIANTS
from warp_nutbolt.learners.imitation.dagger import DEFAULT_BETAS
from warp_nutbolt.learners.ppo.config import LoopConfig, PPOConfig


@dataclass(frozen=True)
class TrainConfig:
    """Everything one `warp-nutbolt train` run needs; written to DIR/config.json."""

    variant: str = "rt-ir"
    device: str = "cpu"
    worlds: int = 4
    thread: str = "helix"
    seed: int = 0
    iterations: int = 10
    task: str = "nut"
    """'nut' (the paper's task) or 'point-mass' (our toy task for checking the learner)."""
    learner: str = "ours"
    """'ours' (learners/ppo/) or 'skrl' (skrl's PPO, the paper's learner: learners/skrl.py)."""
    env_overrides: dict = field(default_factory=dict)
    """SimConfig / TaskConfig fields for `make_env`, e.g. {"episode_length": 700}."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    checkpoint_every: int = 1
    snapshot_every: int = 0
    """Keep checkpoints/iteration-NNNNNN.pt every this many PPO iterations (0: only latest.pt and
    best.pt): a run read at more than one budget, as a ranking of variants may turn over between
    budgets (docs/reproduction.md, Table I on the CPU)."""
    pretrain_expert_episodes: int = 0
    """Before PPO, clone the scripted expert's behaviour (and fit the critic to its returns)
    from this many of its episodes (nut task only; 0: PPO from scratch)."""
    pretrain_action_noise: float = 0.3
    """Noise on the actions the expert's episodes execute (its labels stay clean; DART)."""
    pretrain_steps: int = 2000
    """Optimiser steps of each fit to the expert (the cloning, or each DAgger round)."""
    pretrain_lr: float = 1e-3
    pretrain_batch: int = 4096
    dagger_rounds: int = 0
    """Before PPO, this many DAgger rounds from the paper's start (learners/imitation/dagger.py): the actor
    learns the scripted expert's actions on the states its own actions reach (nut task only)."""
    dagger_worlds: int = 16
    """Worlds of each DAgger round, one episode of the paper's 700 steps each."""
    dagger_betas: tuple[float, ...] = DEFAULT_BETAS
    """Per round, the chance that a step's action is the expert's; 0 after the last."""
    dagger_smooth_expert: bool = False
    """DAgger's expert aligns over the nut with actions continuous in the state
    (expert.ExpertPlan.smooth_alignment), not with a switch."""
    dagger_action_noise: float = 0.0
    """Standard deviation of Gaussian noise on every action DAgger's episodes execute; the labels
    stay the expert's (DART)."""
    dagger_keep_best: bool = True
    """End DAgger as the actor whose own episodes (the beta-0 rounds) succeeded most often, not as
    the last round's fit (learners/imitation/dagger.py)."""
    stagger_episodes: bool = False
    """PPO's first episodes start a uniform 0 .. limit - 1 steps into their time limit (as rsl_rl's
    `init_at_random_ep_len`), so that the worlds' episodes end at different iterations. Without it
    every world resets together and each iteration's batch holds one 32-step window of the same
    phase in all worlds (docs/reproduction.md). The stagger is seen in RT I's remaining-time input."""
    init_from: str | None = None
    """A checkpoint whose learner (actor, critic and their normalisers) this new run starts from;
    the optimiser, the random streams and the curriculum are the run's own (beyond the paper:
    continue a learner under another curriculum, e.g. `curriculum.start_stage`)."""
    init_from_log_std: float | None = None
    """With `init_from`: the policy's log standard deviation starts here, not at the checkpoint's
    (the imitated policy loses its successes under wide exploration noise, docs/reproduction.md)."""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ConfigError(f"variant={self.variant!r} is not a variant; allowed: {', '.join(VARIANTS)}")
        if self.task not in ("nut", "point-mass"):
            raise ConfigError(f"task={self.task!r} is not a task; allowed: nut, point-mass")
        if self.learner not in ("ours", "skrl"):
            raise ConfigError(f"learner={self.learner!r} is not a learner; allowed: ours, skrl")
        self.ppo.check()
        if self.pretrain_expert_episodes < 0 or self.pretrain_steps < 1 or self.pretrain_lr <= 0:
            raise ConfigError("pretrain_expert_episodes must be >= 0, pretrain_steps >= 1 and pretrain_lr > 0")
        if self.pretrain_expert_episodes and self.task != "nut":
            raise ConfigError("pretrain_expert_episodes needs task='nut' (the expert plays the nut task)")
        if self.dagger_rounds < 0 or self.dagger_worlds < 1 or not all(0.0 <= b <= 1.0 for b in self.dagger_betas) or not self.dagger_action_noise >= 0.0:
            raise ConfigError("dagger_rounds must be >= 0, dagger_worlds >= 1, every dagger_betas value in [0, 1] and dagger_action_noise >= 0")
        if self.dagger_rounds and (self.task != "nut" or self.learner != "ours" or self.pretrain_expert_episodes):
            raise ConfigError("dagger_rounds needs task='nut' (the expert plays the nut task), learner='ours' and no --pretrain-expert (DAgger replaces it)")
        if self.init_from_log_std is not None and self.init_from is None:
            raise ConfigError("init_from_log_std sets the exploration of a policy loaded by init_from; give init_from too")
        if self.init_from is not None and (self.task != "nut" or self.learner != "ours" or self.pretrain_expert_episodes or self.dagger_rounds):
            raise ConfigError("init_from needs task='nut', learner='ours' and no expert pre-training or DAgger (it replaces the first learner)")
        if self.stagger_episodes and (self.task != "nut" or self.learner != "ours"):
            raise ConfigError("stagger_episodes needs task='nut' and learner='ours'")
        if self.snapshot_every < 0:
            raise ConfigError(f"snapshot_every={self.snapshot_every!r} must be >= 0 (0 keeps no snapshots)")
        if self.snapshot_every and self.learner != "ours":
            raise ConfigError("snapshot_every keeps our trainer's checkpoints; learner='skrl' writes its own (drop --snapshot-every)")
        if self.iterations < (0 if self.dagger_rounds else 1):
            raise ConfigError(f"iterations={self.iterations!r} must be at least 1 (0 only after DAgger rounds: the imitated policy alone)")

    @property
    def bootstrap_truncation(self) -> bool:
        return VARIANTS[self.variant].bootstrap_truncation

    def loop(self) -> LoopConfig:
        return LoopConfig(
            self.iterations, self.seed, self.checkpoint_every, self.snapshot_every, self.bootstrap_truncation, f"train {self.variant}"
        )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        d.pop("resolved", None)  # the env config these settings resolved to: a record, derived from them
        d.pop("skrl", None)  # which skrl and how it bootstrapped (learners/skrl.py): a record
        d.pop("init_from_source", None)  # what the init_from checkpoint was (training.start_from): a record
        ppo = dict(d.pop("ppo"))
        if "dagger_betas" in d:
            d["dagger_betas"] = tuple(d["dagger_betas"])
        for k in ("actor_hidden", "critic_hidden", "init_action_mean"):
            if k in ppo:
                ppo[k] = tuple(ppo[k])
        # Runs saved before value normalisation existed trained without it.
        ppo.setdefault("normalize_value", False)
        return cls(ppo=PPOConfig(**ppo), **d)


PRESETS = {
    # A couple of minutes on a 2-core CPU, compile excluded: enough to see the pipeline work.
    "quick-cpu": dict(worlds=4, iterations=40, env_overrides={"episode_length": 100}, ppo=PPOConfig(rollout_steps=25)),
    # The paper's scale: 128 worlds; 250k environment steps is about 61 iterations of 32 steps.
    "paper": dict(worlds=128, iterations=62, env_overrides={"episode_length": 700}, ppo=PPOConfig(rollout_steps=32)),
    # The learnable setup on one GPU (docs/reproduction.md): the paper's 1/120 s physics with the
    # stiction weld, the discrete integrator it needs and the controller's pose target, which hold
    # the nut under a first policy's exploration (docs/grip.md) and learn: continued at 1/120 s
    # with the weld, a lineage that had passed one stage at 1/480 s passed three more, on more
    # transitions per second (docs/reproduction.md). The expert-state curriculum,
    # and a first policy that keeps the gripper closed on the nut it starts with. Past stage 0 a
    # stage is judged by its starts with the nut still on the thread: the 2026-12-17 run passed
    # stage 1 on its free-nut starts alone (docs/reproduction.md), and half of a stage's starts come
    # from its new, harder states: the one policy seen there lifted a held nut off its thread.
    # An entropy bonus and staggered episodes keep it exploring there: without them a run's
    # exploration collapsed at stage 1 and it never learned to turn the held nut
    # (docs/reproduction.md, "PPO without demonstrations").
    "learnable-gpu": dict(
        worlds=4096,
        iterations=500,
        stagger_episodes=True,
        env_overrides={
            "physics_dt": 1.0 / 120.0,
            "substeps": 6,
            "integrator": "discrete",
            "gripper": {"stiction": True},
            "controller": {"hold_pose": True},
            "curriculum": {"stages": [0, 0.25, 1, 3, 6], "source": "expert", "min_episodes": 128, "advance_success": 0.5, "expert_episodes": 64, "judge": "on_thread", "new_band_share": 0.5},
        },
        ppo=PPOConfig(init_log_std=-1.0, entropy_coef=0.005, init_action_mean=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5)),
    ),
}
# The demonstration-free recipe (docs/reproduction.md, "PPO without demonstrations"):
# learnable-gpu's scene and curriculum from stage 0, without expert actions, plus the two options
# a lineage that reached the paper's start lacked when it forgot the finish there: half of the
# paper-start stage's starts still drawn from all of the expert's states, and every banked start
# at the expert's own step, so that the remaining time it sees is what the paper's start leaves.
PRESETS["scratch"] = dict(
    PRESETS["learnable-gpu"],
    iterations=2000,
    env_overrides=dict(
        PRESETS["learnable-gpu"]["env_overrides"],
        curriculum=dict(PRESETS["learnable-gpu"]["env_overrides"]["curriculum"], final_replay_share=0.5, expert_time=True),
    ),
)
