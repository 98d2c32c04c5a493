"""What bounds the sdf thread model's throughput: a GPU kernel profile of one policy step, and
the step rate against the mesh and SDF resolution, the thread's contact gap and how often the
narrow phase runs.

The sdf bench's policy steps/s barely grows from 256 to 4096 worlds (docs/performance.md), so the
GPU is already full at 256: the cost is work per world, not launches. This names the kernels that
do that work (torch's profiler sees Warp's launches through CUPTI; the step runs uncaptured here,
so each kernel is its own launch) and measures how the rate moves with the two resolutions that
set the work: the meshes' segments per turn (triangles per thread) and the SDF grid.

Usage: python benchmarks/sdf_cost.py --out DIR [--worlds 1024] [--device cuda] [--skip-profile] [--axes [contact_gaps collide_every ...]]
(`--thread helix --device cpu --worlds 2` checks the script itself on a CPU.)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import traceback
from pathlib import Path

import torch
import warp as wp
from gpu_plan import Candidate  # benchmarks/, this script's own folder

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.io.atomic_write import write_json_atomic
from warp_nutbolt.sim.bench import device_name, run_bench
from warp_nutbolt.sim.simulator import Simulator

RESOLUTIONS = ((48, 512), (48, 256), (24, 512), (24, 256))
"""(segments per turn, SDF max resolution); the first is the default scene."""

CONTACT_GAPS = (0.005, 0.002, 0.001)
"""`sdf.contact_gap` [m], the distance at which the thread meshes start reporting contacts (the
first is the default): a narrower band gives the narrow phase fewer triangle pairs."""

COLLIDE_EVERY = (1, 2, 3, 6)
"""`collide_every`: the narrow phase on every k-th of a policy step's 6 physics steps."""


def kernel_profile(cfg: SimConfig, steps: int = 2, top: int = 15) -> dict:
    """GPU time per kernel name over `steps` uncaptured policy steps, largest first."""
    sim = Simulator(dataclasses.replace(cfg, graph_capture=False))
    sim.set_nut_torque(0.2)
    for _ in range(3):  # compile and settle outside the profile
        sim.step()
    wp.synchronize_device(sim.device)
    activities = [torch.profiler.ProfilerActivity.CPU]
    if sim.device.is_cuda:
        activities.append(torch.profiler.ProfilerActivity.CUDA)
    with torch.profiler.profile(activities=activities) as prof:
        for _ in range(steps):
            sim.step()
        wp.synchronize_device(sim.device)
    sim.check_capacity()
    kernels = []
    for item in prof.key_averages():
        us = getattr(item, "self_device_time_total", None)
        us = getattr(item, "self_cuda_time_total", 0.0) if us is None else us
        if us > 0:
            kernels.append({"name": item.key, "calls": item.count, "gpu_ms_per_policy_step": us / 1e3 / steps})
    kernels.sort(key=lambda k: -k["gpu_ms_per_policy_step"])
    total = sum(k["gpu_ms_per_policy_step"] for k in kernels)
    for k in kernels:
        k["share"] = k["gpu_ms_per_policy_step"] / total if total else 0.0
    # "calls" count every launch of the `steps` profiled policy steps; the times are per policy step.
    return {"worlds": cfg.worlds, "policy_steps_profiled": steps, "gpu_ms_per_policy_step": total, "kernels": kernels[:top], "kernel_names": len(kernels)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--thread", default="sdf", choices=("sdf", "helix"))
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--skip-profile", action="store_true", help="only the rates (the profile is the run's longest part)")
    ap.add_argument("--axes", nargs="*", default=["resolutions", "contact_gaps", "collide_every"], choices=["resolutions", "contact_gaps", "collide_every"], help="the rates to measure (none given: the profile alone)")
    args = ap.parse_args()
    base = SimConfig(worlds=args.worlds, device=args.device, thread=args.thread)
    out = args.out / "sdf_cost.json"
    result = {"device_name": device_name(args.device), "date": time.strftime("%Y-%m-%d"), "thread": args.thread, "profile": None}
    if not args.skip_profile:
        try:
            result["profile"] = kernel_profile(base)
        except Exception as err:  # keep measuring; the error goes into the record
            traceback.print_exc()
            result["profile"] = {"error": repr(err)}
        write_json_atomic(out, result)
    axes = {
        "resolutions": [(Candidate(segments_per_turn=s, sdf_max_resolution=g).apply(base), {"segments_per_turn": s, "sdf_max_resolution": g}) for s, g in RESOLUTIONS],
        "contact_gaps": [(Candidate(contact_gap=gap).apply(base), {"contact_gap": gap}) for gap in CONTACT_GAPS],
        "collide_every": [(Candidate(collide_every=k).apply(base), {"collide_every": k}) for k in COLLIDE_EVERY],
    }
    for axis in args.axes:
        result[axis] = []
        for cfg, point in axes[axis]:
            try:
                r = run_bench(cfg, steps=args.steps, warmup=3, env=False)
            except Exception as err:
                traceback.print_exc()
                r = {"error": repr(err)}
            r.update(point)
            result[axis].append(r)
            write_json_atomic(out, result)
            print(json.dumps(r), flush=True)

    print(f"\ncard: {result['device_name']}  date: {result['date']}  thread: {args.thread}  worlds: {args.worlds}")
    prof = result["profile"] or {}
    if "kernels" in prof:
        print(f"GPU time per policy step {prof['gpu_ms_per_policy_step']:.2f} ms over {prof['kernel_names']} kernel names")
        for k in prof["kernels"]:
            print(f"  {k['share']:6.1%} {k['gpu_ms_per_policy_step']:9.3f} ms  {k['calls']:6d} calls  {k['name'][:90]}")
    for axis in args.axes:
        for r in result[axis]:
            point = ", ".join(f"{k} {r[k]}" for k in ("segments_per_turn", "sdf_max_resolution", "contact_gap", "collide_every") if k in r)
            print(f"{point:45s} {r.get('policy_steps_per_s', 0):12,.0f} policy steps/s  {r.get('error', '')}")


if __name__ == "__main__":
    main()
