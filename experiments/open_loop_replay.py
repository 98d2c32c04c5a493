"""Open loop, as on the real arm: in how many trials does the exported trajectory still unscrew the nut?

The paper played its policy's joint targets on the UR5e open-loop, clipped against large joint
changes. Here each trial of an episode file is exported as the real arm would get it
(`export-trajectory`: clipped, jerk-limited, at `--rate`) and all of them are replayed together,
one world each, open-loop in the episode's own simulation (`replay-trajectory`). The report sets
each trial's open-loop outcome beside its closed-loop one (the episode's own success).

    python experiments/open_loop_replay.py --episode EVAL/episodes.npz --out DIR [--trials 20] [limits]
    python experiments/open_loop_replay.py --expert --physics-dt 1/480 --seed 300000 --out DIR [limits]

`--expert` first records the scripted expert's trials (seeds seed .. seed + trials - 1) at the
given physics step, the one learned policies train at being 1/480 s (`--preset learnable-gpu`).
Writes DIR/trajectories/trial-K.csv (+ .json sidecars) and DIR/open_loop.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.evaluation.trials import table_one, wilson_interval
from warp_nutbolt.hardware.check import TrajectoryError
from warp_nutbolt.hardware.export import DEFAULT_LOOKAHEAD, export_trajectory
from warp_nutbolt.hardware.limits import add_motion_limit_arguments, motion_limits_from_arguments
from warp_nutbolt.hardware.replay import replay_trajectories
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.episode_file import read_episode


def record_expert_trials(out: Path, trials: int, seed: int, physics_dt: float) -> Path:
    from warp_nutbolt.evaluation.recorder import record_expert

    substeps = round(SimConfig().policy_dt / physics_dt)
    if abs(substeps * physics_dt - SimConfig().policy_dt) > 1e-9:
        sys.exit(f"--physics-dt {physics_dt} does not divide the 1/20 s policy step; give 1/N")
    return record_expert(out, trials=trials, seed=seed, physics_dt=physics_dt, substeps=substeps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    source = ap.add_mutually_exclusive_group(required=True)
    source.add_argument("--episode", type=Path, help="an episode file (eval's episodes.npz)")
    source.add_argument("--expert", action="store_true", help="record the scripted expert's trials first")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--trials", type=int, default=20, help="trials 0 .. N-1 of the file (default 20)")
    ap.add_argument("--seed", type=int, default=300_000, help="--expert: seed of trial 0")
    ap.add_argument("--physics-dt", type=Fraction, default=Fraction(1, 480), help="--expert: physics step [s], e.g. 1/480")
    ap.add_argument("--rate", type=float, default=480.0)
    add_motion_limit_arguments(ap)
    ap.add_argument("--lookahead", type=int, default=DEFAULT_LOOKAHEAD, help="waypoints the export aims beyond the one due (0: the former plan)")
    args = ap.parse_args()
    if args.trials < 1:
        ap.error("--trials must be at least 1")
    if args.lookahead < 0:
        ap.error("--lookahead must be 0 or more")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    episode = args.episode
    if args.expert:
        episode = record_expert_trials(args.out / "episodes.npz", args.trials, args.seed, float(args.physics_dt))
    elif not episode.is_file():
        ap.error(f"{episode}: no such episode file (eval writes one as DIR/episodes.npz)")
    ep = read_episode(episode)
    if args.trials > ep.trials:
        ap.error(f"{episode} holds {ep.trials} trials; give --trials {ep.trials} or fewer")
    closed_loop = table_one(ep)["per_trial"]
    # How far each joint was from its command in the closed-loop episode: what an open-loop replay
    # of the commands cannot reproduce.
    command_error = np.abs(ep["joint_q"][:, :, :6] - ep["targets"][:, :, :6]).max(axis=1)  # [trials, 6]
    limits = motion_limits_from_arguments(args)
    paths, clipped, refused = {}, {}, {}
    for k in range(args.trials):
        # A trial the exporter refuses (its jerk-limited plan leaves a joint's range) is one the
        # real arm would not run: it counts as an open-loop failure, with the reason.
        try:
            path, _ = export_trajectory(episode, args.out / "trajectories" / f"trial-{k}.csv", trial=k, rate=args.rate, limits=limits, lookahead=args.lookahead)
        except TrajectoryError as err:
            refused[k] = str(err)
            continue
        paths[k] = path
        clipped[k] = json.loads(path.with_suffix(".json").read_text())["clipping"]["clipped_steps"]
    exported_s = time.perf_counter() - started
    reports = dict(zip(paths, replay_trajectories(list(paths.values())))) if paths else {}
    trials = []
    for k, closed in enumerate(closed_loop[: args.trials]):
        if k in refused:
            trials.append({"trial": k, "closed_loop_success": bool(closed["success"]), "open_loop_success": False, "open_loop_separated": False, "export_refused": refused[k], "closed_loop_command_error_max_rad": command_error[k].tolist()})
            continue
        report = reports[k]
        trials.append({
            "trial": k,
            "closed_loop_success": bool(closed["success"]),
            "open_loop_success": report["nut_separated"] and report["nut_within_target_band"],
            "open_loop_separated": report["nut_separated"],
            "clipped_steps": clipped[k],
            "nut_turns_closed_loop": report["episode_nut_turns"],
            "nut_turns_open_loop": report["nut_turns"],
            "tracking_error_max_rad": max(report["tracking_error_max_rad"]),
            "closed_loop_command_error_max_rad": command_error[k].tolist(),
        })  # fmt: skip
    n = len(trials)
    both = sum(t["closed_loop_success"] and t["open_loop_success"] for t in trials)
    opened = sum(t["open_loop_success"] for t in trials)
    closed_n = sum(t["closed_loop_success"] for t in trials)
    result = {
        "episode": str(episode),
        "controller": ep.metadata.get("controller"),
        "physics_dt_s": ep.metadata["sim_config"]["physics_dt"],
        "trials": n,
        "rate_hz": args.rate,
        "limits": {"velocity": args.velocity, "acceleration": args.acceleration, "jerk": args.jerk, "clip_per_step": args.clip_per_step},
        "lookahead_waypoints": args.lookahead,
        "closed_loop_successes": closed_n,
        "open_loop_successes": opened,
        "open_loop_success_wilson95": list(wilson_interval(opened, n)),
        "open_loop_successes_of_closed_loop_successes": both,
        "open_loop_separated": sum(t["open_loop_separated"] for t in trials),
        "export_refused": len(refused),
        "closed_loop_trials_with_a_joint_0.3_rad_off_its_command": int((command_error[:n].max(axis=1) > 0.3).sum()),
        "closed_loop_command_error_max_rad": command_error[:n].max(axis=0).tolist(),
        "export_s": round(exported_s, 1),
        "replay_s": round(time.perf_counter() - started - exported_s, 1),
        "command": " ".join(sys.argv),
        "per_trial": trials,
    }
    write_text_atomic(args.out / "open_loop.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "per_trial"}))


if __name__ == "__main__":
    main()
