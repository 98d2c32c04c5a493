"""Throughput of the full scene: policy steps (6 physics steps each) per second, batched.

The arm holds its start pose above the nut while every nut is driven by a torque above the
thread friction, so the thread model does real work. Warm-up steps (kernel compilation, graph
capture) are excluded; the timed loop has one host synchronisation, at its end.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import warp as wp

from warp_nutbolt.config import SimConfig
from warp_nutbolt.simulator import Simulator


def device_name(device: str) -> str:
    d = wp.get_device(device)
    if d.is_cuda:
        return d.name
    return f"CPU ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)"


def run_bench(cfg: SimConfig, steps: int = 20, warmup: int = 2, nut_torque: float = 0.2) -> dict:
    """Time `steps` policy steps after `warmup`; returns the result record."""
    sim = Simulator(cfg)
    sim.set_nut_torque(nut_torque)
    for _ in range(warmup):
        sim.step()
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - start
    sim.check_capacity()
    world_steps = steps * cfg.worlds
    return {
        "device": cfg.device,
        "device_name": device_name(cfg.device),
        "worlds": cfg.worlds,
        "thread": cfg.thread,
        "substeps": cfg.substeps,
        "physics_dt": cfg.physics_dt,
        "graph_captured": sim.graph_captured,
        "policy_steps_timed": steps,
        "seconds": elapsed,
        "policy_steps_per_s": world_steps / elapsed,
        "physics_steps_per_s": world_steps * cfg.substeps / elapsed,
        "peak_device_memory_bytes": peak_memory(sim.device),
        "date": datetime.date.today().isoformat(),
    }


def peak_memory(device) -> int | None:
    """Peak bytes allocated by Warp's memory pool on a CUDA device; None on the CPU."""
    if not device.is_cuda:
        return None
    return int(wp.get_mempool_used_mem_high(device))


def write_json_atomic(path: Path, payload) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)
