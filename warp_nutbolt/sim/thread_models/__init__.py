"""Thread models: how the nut's thread meets the bolt's. Each is one module here (beside its
kernels in kernels/) and one REGISTRY entry; `SimConfig.thread` names one. The entries are
plain data, so that configuration can be checked without importing Newton."""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class ThreadModelEntry:
    module: str
    class_name: str
    needs_cuda: str = ""
    """Why the model cannot run on the CPU ('' where it can)."""
    sorts_contacts: bool = True
    """`SimConfig.deterministic_contacts`'s default on this thread."""
    collide_every: int = 1
    """`SimConfig.collide_every`'s default on this thread (at most the policy step's substeps)."""


REGISTRY = {
    "helix": ThreadModelEntry("warp_nutbolt.sim.thread_models.helix", "HelixThread"),
    # Sorted, Newton's mesh-contact reduction holds too few triangle pairs for more than a few
    # dozen worlds (config.NEWTON_SORTED_TRIANGLE_PAIRS_MAX). The narrow phase on every second
    # physics step: the fastest setting of the sdf study that kept the thread's fidelity
    # (docs/performance.md, "The sdf thread's defaults").
    "sdf": ThreadModelEntry(
        "warp_nutbolt.sim.thread_models.sdf", "SdfThread", needs_cuda="Newton's SDF mesh contact runs only on CUDA", sorts_contacts=False, collide_every=2
    ),
}


def thread_model_class(name: str):
    """The ThreadModel subclass registered as `name` (imports its module)."""
    entry = REGISTRY[name]
    return getattr(importlib.import_module(entry.module), entry.class_name)
