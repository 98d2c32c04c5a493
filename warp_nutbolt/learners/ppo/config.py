"""PPO hyperparameters and the training loop's settings: what the learner needs, nothing of the task."""

from __future__ import annotations

from dataclasses import dataclass

from warp_nutbolt.config.errors import ConfigError

ACTIVATION_NAMES = ("elu", "relu", "tanh", "silu")


@dataclass(frozen=True)
class PPOConfig:
    rollout_steps: int = 32
    """Policy steps per world per iteration (T)."""
    epochs: int = 5
    minibatches: int = 4
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    value_clip: float = 0.2
    """Clip of the value update around the rollout's prediction, in the critic's units: with
    `normalize_value` a fraction of the returns' running standard deviation (relative), else
    absolute; <= 0 turns the clip off."""
    normalize_value: bool = True
    """The critic predicts returns scaled by their running mean and standard deviation (as
    rl_games and rsl_rl do): the 700-step task's returns run to 10^4, and an unscaled critic
    with an absolute clip moved each value by at most 0.2 per update."""
    value_coef: float = 1.0
    entropy_coef: float = 0.0
    max_grad_norm: float = 1.0
    learning_rate: float = 5e-4
    kl_threshold: float = 0.008
    """KL target of the adaptive learning rate (SKRL's KLAdaptiveLR)."""
    min_lr: float = 1e-6
    max_lr: float = 1e-2
    actor_hidden: tuple[int, ...] = (256, 128, 64)
    critic_hidden: tuple[int, ...] = (256, 128, 64)
    activation: str = "elu"
    init_log_std: float = 0.0
    init_action_mean: tuple[float, ...] = ()
    """The first policy's mean action, one value per action (empty: all 0). Zero is no motion
    for the arm, but a half-open gripper for A_g, which drops a held nut; the learnable setup
    starts the gripper closed (A_g = -0.5, the expert's grip)."""
    normalize_obs: bool = True
    freeze_obs_norm: bool = False
    """Rollouts leave the observation normaliser as the run starts (from imitation or
    `--init-from`). The log-probabilities PPO compares are taken at the rollout and again at the
    update; for a narrow policy the normaliser's drift between the two alone reads as a large KL,
    and the KL schedule cuts the learning rate to its floor (docs/reproduction.md)."""
    critic_warmup_iterations: int = 0
    """The run's first N iterations fit only the critic, at `critic_warmup_lr`: the actor, its
    exploration and the KL schedule stay as they are. For PPO after imitation, whose critic knows
    nothing of the imitated policy's returns: its advantages would be noise that walks a narrow
    policy off its successes (docs/reproduction.md)."""
    critic_warmup_lr: float = 5e-4
    anchor_coef: float = 0.0
    """Weight of KL(pi_anchor || pi) in the loss, pi_anchor the actor as the run's first PPO
    iteration found it (after imitation or `--init-from`; kept in the checkpoints): PPO
    regularised toward the imitated policy, as DAPG's behaviour-cloning term does. 0: off."""
    cuda_graph: bool = True
    """On CUDA, replay each minibatch step as a CUDA graph (same math, far fewer launches); no
    effect on the CPU or with several ranks. On the H100 it cut the update from 0.091 s to 0.038 s
    per iteration at 4096 worlds (docs/performance.md)."""

    def check(self) -> None:
        """ConfigError naming the first setting out of its range."""
        if self.activation not in ACTIVATION_NAMES:
            raise ConfigError(f"ppo.activation={self.activation!r}; allowed: {', '.join(ACTIVATION_NAMES)}")
        if self.minibatches < 1 or self.rollout_steps < 1 or self.epochs < 1:
            raise ConfigError("ppo.minibatches, ppo.rollout_steps and ppo.epochs must be at least 1")
        for name in ("gamma", "lam"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ConfigError(f"ppo.{name}={getattr(self, name)!r} must lie in (0, 1]")
        if any(not -1.0 <= m <= 1.0 for m in self.init_action_mean):
            raise ConfigError(f"ppo.init_action_mean={list(self.init_action_mean)!r} must lie in [-1, 1] (actions are clipped there)")
        if self.critic_warmup_iterations < 0 or self.critic_warmup_lr <= 0 or self.anchor_coef < 0:
            raise ConfigError("ppo.critic_warmup_iterations and ppo.anchor_coef must be >= 0, ppo.critic_warmup_lr > 0")
        if self.learning_rate <= 0 or not self.min_lr <= self.learning_rate <= self.max_lr:
            raise ConfigError("ppo.learning_rate must be positive and within [ppo.min_lr, ppo.max_lr]")


@dataclass(frozen=True)
class LoopConfig:
    """How long the trainer runs and what it seeds and saves; built from a run's TrainConfig
    (config/train.py), which also says how the env is made."""

    iterations: int
    seed: int = 0
    """Seeds the learner's torch generators (the env's worlds are seeded where it is built)."""
    checkpoint_every: int = 1
    snapshot_every: int = 0
    """Also keep checkpoints/iteration-NNNNNN.pt every this many iterations (0: none), so that one
    run can be evaluated at several budgets."""
    bootstrap_truncation: bool = False
    """Partial-episode bootstrapping: a truncated step is valued at its final observation."""
    label: str = "train"
    """The progress bar's name."""
