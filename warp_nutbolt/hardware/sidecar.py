"""The JSON sidecar beside an exported trajectory CSV: where it lies, and the simulation the
exported episode ran in, which the export, the open-loop replay and the arm's player all read."""

from __future__ import annotations

from pathlib import Path


def sidecar_path(csv: Path) -> Path:
    return Path(csv).with_suffix(".json")


def episode_sim_config(meta: dict, device: str, thread: str):
    """One world of the simulation the exported episode ran in (its physics step, substeps, robot
    and scene, from the sidecar's sim_config), on `device` with `thread`; the defaults for a file
    whose sidecar has none."""
    from warp_nutbolt.config.from_dict import config_from_dict
    from warp_nutbolt.config.sim import SimConfig

    recorded = meta.get("sim_config")
    if not recorded:
        return SimConfig(worlds=1, device=device, thread=thread)
    return config_from_dict(SimConfig, {**recorded, "worlds": 1, "device": device, "thread": thread})
