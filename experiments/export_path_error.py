"""How far an exported trajectory strays from the path the arm took in closed loop, per lookahead.

Open loop, the real arm gets the exported file and no feedback; where the file leaves the path
the simulated arm followed while the policy watched, the nut sees a different motion. For each
trial of an episode file and each `--lookahead`, this exports the trial (`export_trajectory`'s
waypoints and up-sampling, without writing files), checks it, and takes the largest difference
per joint between the file, sampled at the policy steps, and the episode's joint positions.

    python experiments/export_path_error.py --episode EVAL/episodes.npz --trials 20 --lookahead 0 1 2 3 4 --out OUT.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from warp_nutbolt.hardware.check import check_trajectory
from warp_nutbolt.hardware.export import trial_waypoints, upsample
from warp_nutbolt.hardware.limits import MotionLimits, add_motion_limit_arguments, motion_limits_from_arguments
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.episode_file import read_episode


def path_error(episode, trial: int, limits: MotionLimits, rate: float, lookahead: int) -> tuple[np.ndarray, bool]:
    """Largest |file - closed-loop joints| per arm joint at the policy steps, and whether the file passes its check."""
    waypoints, _ = trial_waypoints(episode, trial, limits)
    dt = episode.metadata["policy_dt"]
    samples = upsample(waypoints, dt, rate, limits, lookahead=lookahead)
    joints = episode["joint_q"][trial][:, :6].astype(np.float64)
    at_steps = np.minimum(np.round(np.arange(len(joints)) * dt * rate).astype(int), len(samples) - 1)
    return np.abs(samples[at_steps, 1:7] - joints).max(axis=0), check_trajectory(samples, rate, limits).ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episode", type=Path, required=True)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--lookahead", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--rate", type=float, default=480.0)
    add_motion_limit_arguments(ap)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    if not args.episode.is_file():
        ap.error(f"--episode {args.episode}: no such file")
    if min(args.lookahead) < 0:
        ap.error("--lookahead values must be 0 or more")
    episode = read_episode(args.episode)
    trials = min(args.trials, episode.trials)
    limits = motion_limits_from_arguments(args)
    rows = []
    for lookahead in args.lookahead:
        errors, passed = zip(*(path_error(episode, k, limits, args.rate, lookahead) for k in range(trials)))
        worst = np.max(errors, axis=0)
        rows.append({"lookahead": lookahead, "max_error_rad_per_joint": worst.round(4).tolist(), "all_pass_check": all(passed)})
        print(f"lookahead {lookahead}: largest error per joint [rad] {np.round(worst, 3).tolist()}, all pass the check: {all(passed)}", flush=True)
    result = {"episode": str(args.episode), "trials": trials, "rate_hz": args.rate, "limits": dataclasses.asdict(limits), "rows": rows}
    write_text_atomic(args.out, json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
