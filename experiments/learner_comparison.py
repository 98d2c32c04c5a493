"""Our PPO beside skrl's at the same transitions and seeds, on the CPU: (a) the point-mass task, (b) the easiest stage of the start-state curriculum.

Each case trains both learners through the CLI (`train --learner ours|skrl`, plus skrl with its
own time-limit handling on the point mass), evaluates each final policy on held-out seeds
(100000 + i) and writes, under --out: the runs, comparison.json (final training return and
success, evaluation success with its Wilson interval, transitions/s) and learning_curves.png.

Usage: python experiments/learner_comparison.py --out runs/learner-comparison [--only point-mass stage0]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

CLI = [sys.executable, "-m", "warp_nutbolt"]
EVAL_SEED = 100_000

POINT_MASS = ["--task", "point-mass", "--worlds", "64", "--iterations", "200", "--rollout-steps", "16"]
STAGE0 = [
    "--worlds", "16", "--iterations", "60", "--episode-length", "100", "--rollout-steps", "50",
    "--set", "physics_dt=0.0020833333333333333", "--set", "substeps=24", "--set", "reward.held_over_c_radius=0.005",
    "--set", "ppo.init_log_std=-1.0", "--set", "ppo.init_action_mean=[0,0,0,0,0,0,-0.5]",
    "--set", "curriculum.stages=[0]", "--set", 'curriculum.source="expert"', "--set", "curriculum.expert_episodes=8",
]  # fmt: skip
"""The 2026-12-16 CPU curriculum run's settings (docs/reproduction.md), held at its first stage (the
nut just off the thread, in the hand): 48k transitions each."""

CASES = {
    "point-mass": (POINT_MASS, [("ours", []), ("skrl", ["--learner", "skrl"]), ("skrl-native-time-limits", ["--learner", "skrl", "--skrl-time-limits", "skrl"])], 100),
    "stage0": (STAGE0, [("ours", []), ("skrl", ["--learner", "skrl"])], 20),
    # Value clipping off: the two learners' losses then coincide (skrl clips the value prediction
    # alone; ours takes the larger of the clipped and unclipped errors).
    "point-mass-no-value-clip": (POINT_MASS + ["--set", "ppo.value_clip=0"], [("ours", []), ("skrl", ["--learner", "skrl"])], 100),
}


def run(cmd: list[str], log: Path) -> float:
    start = time.monotonic()
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
    if rc != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({rc}); see {log}")
    return time.monotonic() - start


def summary(run_dir: Path, eval_dir: Path, wall: float) -> dict:
    records = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]
    ended = [r for r in records if r.get("episodes")][-10:]
    episodes = sum(r["episodes"] for r in ended)
    ev = json.loads((eval_dir / "eval.json").read_text())
    return {
        "transitions": records[-1]["transitions"],
        "train_return_last10": sum(r["episode_return_mean"] * r["episodes"] for r in ended) / episodes,
        "train_success_last10": sum(r["success_rate"] * r["episodes"] for r in ended) / episodes,
        "transitions_per_s": records[-1]["transitions"] / sum(r["rollout_s"] + r["update_s"] for r in records),
        "wall_s": wall,
        "eval_trials": ev["trials"],
        "eval_success_rate": ev["success_rate"],
        "eval_success_rate_wilson95": ev["success_rate_wilson95"],
        **({"eval_return_mean": ev["return_mean"]} if "return_mean" in ev else {}),
        "curve": [(r["transitions"], r["episode_return_mean"], r["success_rate"]) for r in records if r.get("episodes")],
    }


def plot(results: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.6 * len(results)), squeeze=False)
    for row, (case, learners) in enumerate(results.items()):
        for name, r in learners.items():
            t, ret, sr = zip(*r["curve"])
            axes[row][0].plot(t, ret, label=name)
            axes[row][1].plot(t, sr, label=name)
        axes[row][0].set_title(f"{case}: episode return (training)")
        axes[row][1].set_title(f"{case}: success of ended episodes (training)")
        for ax in axes[row]:
            ax.set_xlabel("transitions")
            ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", nargs="+", choices=tuple(CASES), default=tuple(CASES))
    args = ap.parse_args()
    path = args.out / "comparison.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    for case in args.only:
        settings, learners, trials = CASES[case]
        results[case] = {}
        for name, extra in learners:
            run_dir, eval_dir = args.out / case / name, args.out / case / name / "eval"
            if run_dir.exists():
                raise SystemExit(f"{run_dir} exists; remove it to run this case again")
            train = [*CLI, "train", *settings, *extra, "--seed", "0", "--no-progress", "--out", str(run_dir)]
            wall = run(train, args.out / case / f"{name}.train.log")
            run([*CLI, "eval", "--checkpoint", str(run_dir / "checkpoints" / "latest.pt"), "--trials", str(trials), "--seed", str(EVAL_SEED), "--out", str(eval_dir)], args.out / case / f"{name}.eval.log")
            results[case][name] = summary(run_dir, eval_dir, wall)
            results[case][name]["command"] = " ".join(["warp-nutbolt", *train[3:]])
            path.write_text(json.dumps(results, indent=1) + "\n")
            print(case, name, {k: v for k, v in results[case][name].items() if k not in ("curve", "command")}, flush=True)
    plot(results, args.out / "learning_curves.png")


if __name__ == "__main__":
    main()
