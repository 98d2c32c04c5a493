"""The Gymnasium ids of our tasks, registered when `warp_nutbolt` is imported (the env itself,
and torch, load only when `gymnasium.make_vec` builds one: tasks/gymnasium_env.py)."""

from __future__ import annotations

import gymnasium

from warp_nutbolt.config.sim import THREAD_MODELS
from warp_nutbolt.config.task import VARIANTS

NAMESPACE = "WarpNutbolt"


def env_id(task: str, variant: str, thread: str = "helix") -> str:
    """The registered id: WarpNutbolt/Unscrew-rt-ir-v0, .../Unscrew-rt-ir-sdf-v0, .../PointMass-ppo-v0."""
    if task == "point-mass":
        return f"{NAMESPACE}/PointMass-{variant}-v0"
    return f"{NAMESPACE}/Unscrew-{variant}{'' if thread == 'helix' else '-' + thread}-v0"


def register_all() -> None:
    """One id per task, variant and thread model (idempotent)."""
    for variant in VARIANTS:
        for task, thread in [("point-mass", "helix")] + [("nut", t) for t in THREAD_MODELS]:
            name = env_id(task, variant, thread)
            if name not in gymnasium.registry:
                gymnasium.register(
                    name,
                    vector_entry_point="warp_nutbolt.tasks.gymnasium_env:WarpNutboltVectorEnv",
                    kwargs={"task": task, "variant": variant, "thread": thread},
                )
