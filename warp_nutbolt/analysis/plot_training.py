"""Learning curves of several runs side by side, from their metrics.jsonl.

Usage: python -m warp_nutbolt.analysis.plot_training RUN_DIR... --out curves.png [--panels paper|learning]
Panels 'paper': episode return, the mean per-step r_IM and r_NT1 terms, and transitions/s.
Panels 'learning': episode return, success rate of the episodes that ended (from the curriculum's
start states), the phase metrics (both fingers on the nut, nut lifted into r_TL's band) and the
curriculum stage.
Panels 'critic' (PPO after imitation): success rate, the critic's explained variance, the
approximate KL of each update, KL to the anchor (ppo.anchor_coef) and the learning rate.
Panels 'curriculum' (expert-state starts): the success of the current stage's episodes by how
they started (the nut held on its thread, on its thread but not held, off the thread), the
policy's entropy and the stage.
`--window N` pools the success rates over the episodes of N iterations (a 700-step episode ends
in one iteration of 22 per world: with few worlds one iteration's rate is of 0-2 episodes).
`--chain` draws the runs as one lineage, each continuing the one before (`train --init-from`):
a run's transitions count on from the last of the run before.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from warp_nutbolt.io.atomic_write import atomic_file

PANEL_SETS = {
    "paper": (
        ("episode_return_mean", "episode return"),
        ("reward_term_mean/im", "mean r_IM per step"),
        ("reward_term_mean/nt1", "mean r_NT1 per step"),
        ("transitions_per_s", "transitions/s"),
    ),
    "critic": (
        ("success_rate", "success rate (episodes ended)"),
        ("explained_variance", "critic explained variance"),
        ("approx_kl", "approx. KL per update"),
        ("anchor_kl", "KL to the anchor"),
        ("lr", "learning rate"),
    ),
    "learning": (
        ("episode_return_mean", "episode return"),
        ("success_rate", "success rate (episodes ended)"),
        ("phase/grasped", "fraction of steps grasped"),
        ("phase/lifted", "fraction of steps lifted"),
        ("phase/turns_to_go", "turns to go, mean over steps"),
        ("curriculum_stage", "curriculum stage"),
    ),
    "curriculum": (
        ("curriculum_start/held/success_rate", "success, started held on the thread"),
        ("curriculum_start/not_held/success_rate", "success, started on the thread, not held"),
        ("curriculum_start/off_thread/success_rate", "success, started off the thread"),
        ("entropy", "policy entropy"),
        ("curriculum_stage", "curriculum stage"),
    ),
}

EPISODE_COUNT = {
    "success_rate": "episodes",
    "curriculum_start/held/success_rate": "curriculum_start/held/episodes",
    "curriculum_start/not_held/success_rate": "curriculum_start/not_held/episodes",
    "curriculum_start/off_thread/success_rate": "curriculum_start/off_thread/episodes",
}
"""Each pooled rate and the count of episodes it is a rate of."""


def pooled_success(x: list[float], records: list[dict], window: int, rate: str = "success_rate") -> list[tuple[float, float]]:
    """(transitions at the window's end, successes / episodes) over consecutive windows of
    `window` iterations that ended episodes; `rate` one of EPISODE_COUNT's keys."""
    count = EPISODE_COUNT[rate]
    pts = []
    for start in range(0, len(records), window):
        chunk = records[start : start + window]
        episodes = sum(r.get(count) or 0 for r in chunk)
        if episodes:
            successes = sum((r.get(rate) or 0.0) * (r.get(count) or 0) for r in chunk)
            pts.append((x[start + len(chunk) - 1], successes / episodes))
    return pts


def transitions_axes(runs: list[list[dict]], chain: bool) -> list[list[float]]:
    """Each run's transitions [M], per iteration; with `chain`, each run counting on from the
    last of the run before."""
    axes, offset = [], 0.0
    for records in runs:
        x = [offset + r["transitions"] / 1e6 for r in records]
        if chain and x:
            offset = x[-1]
        axes.append(x)
    return axes


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--panels", choices=tuple(PANEL_SETS), default="paper")
    ap.add_argument("--window", type=int, default=1, help="iterations pooled for the success rates (default 1)")
    ap.add_argument("--chain", action="store_true", help="the runs are one lineage, each continuing the one before")
    args = ap.parse_args(argv)
    PANELS = PANEL_SETS[args.panels]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    runs = [[json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line] for run in args.runs]
    for run, records, x in zip(args.runs, runs, transitions_axes(runs, args.chain)):
        for ax, (key, _) in zip(axes, PANELS):
            if key in EPISODE_COUNT and args.window > 1:
                pts = pooled_success(x, records, args.window, key)
            else:
                pts = [(xi, r[key]) for xi, r in zip(x, records) if r.get(key) is not None]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=run.name)
    for ax, (key, title) in zip(axes, PANELS):
        if key == "lr":
            ax.set_yscale("log")
        if key == "explained_variance":
            ax.set_ylim(-3.0, 1.05)  # a fitted critic's is near 1; below -3 is no fit at all
        ax.set_title(title)
        ax.set_xlabel("transitions [M]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_file(args.out, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
