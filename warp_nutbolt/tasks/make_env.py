"""Building the unscrewing task from names and overrides: its configs checked, and the start
bank of an expert-state curriculum played before the env is built and handed to it, so that the
env knows nothing of the expert (tasks/unscrew.py) and the expert's rollouts build envs of their own
(experts/rollout.py) without a cycle."""

from __future__ import annotations

import dataclasses

from warp_nutbolt.config.from_dict import config_from_dict
from warp_nutbolt.config.sim import ConfigError, SimConfig
from warp_nutbolt.config.task import TaskConfig
from warp_nutbolt.experts.rollout import curriculum_start_bank
from warp_nutbolt.tasks.unscrew import UnscrewEnv

SIM_FIELDS = {f.name for f in dataclasses.fields(SimConfig)} - {"worlds", "device", "thread"}
TASK_FIELDS = {f.name for f in dataclasses.fields(TaskConfig)} - {"variant", "seed"}


def env_configs(device: str = "cpu", worlds: int = 4, variant: str = "rt-ir", thread: str = "helix", seed: int = 0, **overrides) -> tuple[SimConfig, TaskConfig]:
    """The SimConfig and TaskConfig that `overrides` describe, checked without building anything.
    A nested group may be given whole (`reward=RewardParams(...)`) or as a partial dict
    (`reward={"im_near_nut_only": True}`, as a run's config.json stores it)."""
    unknown = sorted(set(overrides) - SIM_FIELDS - TASK_FIELDS)
    if unknown:
        raise ConfigError(
            f"unknown override(s) {', '.join(unknown)}; allowed: {', '.join(sorted(SIM_FIELDS | TASK_FIELDS))}"
        )
    sim = {k: v for k, v in overrides.items() if k in SIM_FIELDS} | {"worlds": worlds, "device": device, "thread": thread}
    task = {k: v for k, v in overrides.items() if k in TASK_FIELDS} | {"variant": variant, "seed": seed}
    return config_from_dict(SimConfig, sim, strict=True), config_from_dict(TaskConfig, task, strict=True)


def build_env(sim_cfg: SimConfig, task_cfg: TaskConfig) -> UnscrewEnv:
    """The env for these configs, with its curriculum's start bank when the curriculum draws its
    starts from the expert's states."""
    return UnscrewEnv(sim_cfg, task_cfg, start_bank=curriculum_start_bank(sim_cfg, task_cfg))


def make_env(
    device: str = "cpu", worlds: int = 4, variant: str = "rt-ir", thread: str = "helix", seed: int = 0, verbose: bool = False, **overrides
) -> UnscrewEnv:
    """Build the task. `overrides` may set any SimConfig or TaskConfig field by name
    (e.g. `episode_length=100`, `substeps=6`, `reward={"im_near_nut_only": True}`). Warp's own
    info messages (banner, kernel module loads) show only with `verbose` (sim/warp_messages.py)."""
    from warp_nutbolt.sim.warp_messages import quiet_warp

    quiet_warp(verbose)
    return build_env(*env_configs(device, worlds, variant, thread, seed, **overrides))
