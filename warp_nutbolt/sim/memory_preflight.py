"""Before building worlds: will they fit? A world count is refused, naming both numbers, when its
estimated memory exceeds what is free on the device that would hold it (host RAM for the CPU,
device memory for CUDA), instead of growing until the machine kills the process.

The estimate is a fixed part plus a measured amount per world (docs/performance.md, "Memory per
world"): the scene's and the solver's per-world buffers dominate; PPO's rollout storage adds
about 6 kB per world at 25 rollout steps.
"""

from __future__ import annotations

from dataclasses import dataclass

from warp_nutbolt.config.errors import ConfigError

MAX_WORLDS = 1 << 20
"""The most worlds one simulator builds; past this a count is a typo, not a plan."""


@dataclass(frozen=True)
class MemoryFootprint:
    fixed: float
    """Bytes for any world count (kernels, meshes, the solver's model)."""
    per_world: float
    """Bytes more per world."""
    measured: str
    """Where the per-world figure comes from."""


FOOTPRINTS = {
    ("cpu", "helix", "point"): MemoryFootprint(300e6, 250e3, "host RSS, 8 and 128 worlds of make_env, CPU"),
    ("cuda", "helix", "point"): MemoryFootprint(100e6, 170e3, "peak device memory, 4096 worlds of bench, H100"),
    ("cuda", "sdf", "point"): MemoryFootprint(500e6, 2.32e6, "peak device memory, 4096 worlds of bench, H100"),
    ("cuda", "sdf", "hydroelastic"): MemoryFootprint(1e9, 71e6, "peak device memory, 1024 worlds of bench, H100"),
}


def footprint(cfg) -> MemoryFootprint:
    """The memory model for a SimConfig's device and thread model; a thread model registered
    without a measured figure counts as the helix model (the smallest scene)."""
    kind = "cpu" if cfg.device == "cpu" else "cuda"
    contact = cfg.sdf.contact_model if cfg.thread == "sdf" else "point"
    return FOOTPRINTS.get((kind, cfg.thread, contact), FOOTPRINTS[(kind, "helix", "point")])


def free_bytes(device: str) -> int:
    """Memory free for new worlds [bytes]: MemAvailable of the host for the CPU (Linux), the
    device's free memory for CUDA."""
    if device == "cpu":
        try:
            with open("/proc/meminfo") as f:
                for line in f:
                    if line.startswith("MemAvailable:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
        import os

        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    import warp as wp

    return int(wp.get_device(device).free_memory)


def check_worlds_fit(cfg, free: int | None = None) -> None:
    """Raise ConfigError when `cfg.worlds` worlds would not fit in the memory free on `cfg.device`."""
    model = footprint(cfg)
    need = model.fixed + model.per_world * cfg.worlds
    free = free_bytes(cfg.device) if free is None else free
    if need > free:
        where = "host memory" if cfg.device == "cpu" else f"memory on {cfg.device}"
        fits = max(0, int((free - model.fixed) // model.per_world))
        raise ConfigError(
            f"worlds={cfg.worlds:,} need about {need / 1e9:.1f} GB of {where} ({model.per_world / 1e3:,.0f} kB per world, "
            f"measured as {model.measured}), but {free / 1e9:.1f} GB are free; use at most {fits:,} worlds"
        )
