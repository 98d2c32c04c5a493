"""The contract between the learner and any batched env it trains on.

The learner (learners/ppo/) knows an env only through this Protocol: it is handed an env that
satisfies it (composed in warp_nutbolt/learners/training.py) and never builds one. Everything is a torch
tensor on `torch_device`, shared with the env's device memory, one row per world. As rsl_rl's
VecEnv documents its `extras`, the per-step extras are written down here, as a dataclass.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import torch


@dataclass
class StepExtras:
    """What `step` returns beside (obs, reward, terminated, truncated). The tensors are views of
    the env's buffers: the next `step` overwrites them, so copy what must outlive it."""

    final_obs: torch.Tensor
    """[worlds, obs_dim]: each world's observation before this step's autoreset (equal to `obs`
    where the episode goes on); what partial-episode bootstrapping values at a truncation."""
    reward_terms: dict[str, torch.Tensor] = field(default_factory=dict)
    """Name -> [worlds]: the reward's parts; they sum to the step's reward."""
    metrics: dict[str, torch.Tensor] = field(default_factory=dict)
    """Name -> [worlds]: per-step task measurements. The learner reads 'success' (> 0: the episode
    succeeded by this step) and 'separated' (> 0: its first separation is at or before this step)
    where present, and averages those named in ppo.trainer.PHASE_METRICS."""
    counters: dict[str, torch.Tensor] = field(default_factory=dict)
    """Name -> scalar: counts since the env was built (episodes, faults, ...), logged as log/NAME."""
    fault: torch.Tensor | None = None
    """[worlds] bool: the world was reset this step for a non-finite or out-of-bounds state."""
    episode_step: torch.Tensor | None = None
    """[worlds] int: steps into the current episode after this step (0 just after a reset)."""
    episode_length: torch.Tensor | None = None
    """[worlds] int: the current episode's time limit in policy steps."""


@runtime_checkable
class VecEnv(Protocol):
    """A batch of `num_worlds` worlds stepped together; episodes reset themselves when they end."""

    num_worlds: int
    obs_dim: int
    action_dim: int
    torch_device: torch.device
    policy_dt: float
    """Seconds of task time per step (separation times are reported in seconds)."""

    def reset(self) -> torch.Tensor:
        """Reset every world; return the observation [worlds, obs_dim]."""
        ...

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, StepExtras]:
        """Apply actions [worlds, action_dim] in [-1, 1]; return (obs, reward, terminated, truncated,
        extras). An ended world is reset within the step: `obs` is its next episode's first."""
        ...

    def state_arrays(self) -> dict:
        """Every device array (Warp) that the next step reads: what a checkpoint saves."""
        ...

    def load_state(self, arrays: dict[str, torch.Tensor]) -> None:
        """Restore what `state_arrays` saved (in place: a captured graph keeps its pointers)."""
        ...

    def end_iteration(self, episodes: int, success_rate: float | None, sum_over_ranks: Callable[[torch.Tensor], torch.Tensor] | None = None) -> dict:
        """Called once per training iteration with the episodes that ended in it (all ranks') and
        a function that sums a tensor over the ranks (for counts of the env's own, so that every
        rank adapts alike); the env may adapt (a curriculum advancing) and returns fields for the
        iteration's log."""
        ...
