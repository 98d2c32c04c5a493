"""Training throughput at the learning preset's physics step and at coarser ones, in one run.

The `learnable-gpu` preset trained at 1/480 s with the discrete integrator and the controller's
pose target, because at coarser steps, or with implicitfast, the held nut creeps out of the pads
under exploration; it now trains at the paper's 1/120 s with the stiction weld (docs/grip.md).
This measures what each setting costs or buys, over the first, the preset's former step: it runs
the preset's PPO at each setting in turn, in one process, on the paper's start (no curriculum:
its expert episodes are set-up, not training), and records the transitions per second of each
iteration after the first (which compiles and captures).

Usage: python benchmarks/train_throughput.py --device cpu --worlds 16 --out benchmarks/results/train-throughput-cpu-16.json
       python benchmarks/train_throughput.py --device cpu --worlds 16 --iterations 5 --also 4 5 \
           --out benchmarks/results/train-throughput-cpu-16-stiction.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
from pathlib import Path

from warp_nutbolt.config.train import PRESETS, TrainConfig
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.learners.training import make_trainer
from warp_nutbolt.sim.bench import device_name

SETTINGS = {
    "1/480 s, discrete, pose target (the learnable-gpu preset's before the weld)": {"physics_dt": 1.0 / 480.0, "substeps": 24, "integrator": "discrete", "controller": {"hold_pose": True}},
    "1/480 s, implicitfast (the preset's before)": {"physics_dt": 1.0 / 480.0, "substeps": 24, "integrator": "implicitfast"},
    "1/240 s, discrete, pose target": {"physics_dt": 1.0 / 240.0, "substeps": 12, "integrator": "discrete", "controller": {"hold_pose": True}},
    "1/120 s, discrete (the paper's step)": {"physics_dt": 1.0 / 120.0, "substeps": 6, "integrator": "discrete"},
    "1/120 s, discrete, pose target": {"physics_dt": 1.0 / 120.0, "substeps": 6, "integrator": "discrete", "controller": {"hold_pose": True}},
    "1/120 s, discrete, pose target, stiction weld (the learnable-gpu preset's)": {
        "physics_dt": 1.0 / 120.0, "substeps": 6, "integrator": "discrete", "controller": {"hold_pose": True}, "gripper": {"stiction": True},
    },  # fmt: skip
}


def measure(device: str, worlds: int, iterations: int, rollout_steps: int, also: tuple[int, ...] = tuple(range(1, len(SETTINGS)))) -> dict:
    """The preset's setting, then the settings numbered `also` (1 to len(SETTINGS) - 1, in SETTINGS' order)."""
    preset = PRESETS["learnable-gpu"]
    rows = {}
    names = list(SETTINGS)
    for name in [names[0], *(names[i] for i in also)]:
        physics = SETTINGS[name]
        cfg = TrainConfig(
            device=device, worlds=worlds, iterations=1 + iterations, env_overrides=physics,
            ppo=dataclasses.replace(preset["ppo"], rollout_steps=rollout_steps),
        )  # fmt: skip
        with tempfile.TemporaryDirectory() as out:
            records = make_trainer(cfg, Path(out)).run(progress=False)
        rates = [r["transitions_per_s"] for r in records[1:]]
        rows[name] = {"env_overrides": physics, "transitions_per_s": rates, "median_transitions_per_s": statistics.median(rates)}
    preset_rate = rows[names[0]]["median_transitions_per_s"]
    return {
        "device": device,
        "device_name": device_name(device),
        "worlds": worlds,
        "rollout_steps": rollout_steps,
        "timed_iterations": iterations,
        "rows": rows,
        "over_the_preset": {name: row["median_transitions_per_s"] / preset_rate for name, row in rows.items()},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--iterations", type=int, default=3, help="timed PPO iterations per setting, after one untimed")
    p.add_argument("--rollout-steps", type=int, default=None, help="default: the preset's")
    p.add_argument("--also", type=int, nargs="*", choices=range(1, len(SETTINGS)), default=list(range(1, len(SETTINGS))),
                   help="which other settings to time beside the preset's, by their place in SETTINGS (default: all)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    steps = args.rollout_steps or PRESETS["learnable-gpu"]["ppo"].rollout_steps
    result = measure(args.device, args.worlds, args.iterations, steps, tuple(args.also))
    write_text_atomic(args.out, json.dumps(result, indent=2) + "\n")
    print(json.dumps({"over_the_preset": result["over_the_preset"], "written_to": str(args.out)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
