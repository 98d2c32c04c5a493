"""What sorting each physics step's contacts costs (`SimConfig.deterministic_contacts`).

Sorted contacts make a world's play independent of the other worlds in its batch
(`tests/test_world_index.py`); this measures the price. One process alternates unsorted and
sorted scenes, `--repeats` times each, so both see the same machine state; each entry is
`warp_nutbolt.sim.bench.run_bench`'s record (physics alone, then the task step under fixed random
actions), and the summary gives the sorted/unsorted ratio of the medians.

Usage: python benchmarks/sorted_contacts_cost.py --device cpu --worlds 16 --out benchmarks/results/sorted-contacts-cpu-16.json
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.sim.bench import run_bench

RATES = ("policy_steps_per_s", "env_steps_per_s")


def measure(device: str, worlds: int, steps: int, warmup: int, repeats: int, substeps: int, physics_dt: float) -> dict:
    runs = {"unsorted": [], "sorted": []}
    for _ in range(repeats):
        for name, sort in (("unsorted", False), ("sorted", True)):
            cfg = SimConfig(device=device, worlds=worlds, substeps=substeps, physics_dt=physics_dt, deterministic_contacts=sort)
            runs[name].append(run_bench(cfg, steps=steps, warmup=warmup))
    medians = {name: {k: statistics.median(r[k] for r in records) for k in RATES} for name, records in runs.items()}
    ratio = {k: medians["sorted"][k] / medians["unsorted"][k] for k in RATES}
    return {"device_name": runs["sorted"][0]["device_name"], "worlds": worlds, "medians": medians, "sorted_over_unsorted": ratio, "runs": runs}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--substeps", type=int, default=SimConfig.substeps)
    p.add_argument("--physics-dt", type=float, default=SimConfig.physics_dt)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    result = measure(a.device, a.worlds, a.steps, a.warmup, a.repeats, a.substeps, a.physics_dt)
    write_text_atomic(a.out, json.dumps(result, indent=2) + "\n")
    print(json.dumps({"device_name": result["device_name"], "worlds": a.worlds, "sorted_over_unsorted": result["sorted_over_unsorted"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
