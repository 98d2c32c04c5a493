"""Learning curves of several runs side by side, from their metrics.jsonl.

Usage: python -m warp_nutbolt.analysis.plot_training RUN_DIR... --out curves.png [--panels paper|learning]
Panels 'paper': episode return, the mean per-step r_IM and r_NT1 terms, and transitions/s.
Panels 'learning': episode return, success rate of the episodes that ended (from the curriculum's
start states), the phase metrics (both fingers on the nut, nut lifted into r_TL's band) and the
curriculum stage.
Panels 'critic' (PPO after imitation): success rate, the critic's explained variance, the
approximate KL of each update, KL to the anchor (ppo.anchor_coef) and the learning rate.
`--window N` pools the success rate over the episodes of N iterations (a 700-step episode ends
in one iteration of 22 per world: with few worlds one iteration's rate is of 0-2 episodes).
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
        ("curriculum_stage", "curriculum stage"),
    ),
}


def pooled_success(x: list[float], records: list[dict], window: int) -> list[tuple[float, float]]:
    """(transitions at the window's end, successes / episodes) over consecutive windows of
    `window` iterations that ended episodes."""
    pts = []
    for start in range(0, len(records), window):
        chunk = records[start : start + window]
        episodes = sum(r["episodes"] for r in chunk)
        if episodes:
            successes = sum((r["success_rate"] or 0.0) * r["episodes"] for r in chunk)
            pts.append((x[start + len(chunk) - 1], successes / episodes))
    return pts


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--panels", choices=tuple(PANEL_SETS), default="paper")
    ap.add_argument("--window", type=int, default=1, help="iterations pooled for the success rate (default 1)")
    args = ap.parse_args(argv)
    PANELS = PANEL_SETS[args.panels]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for run in args.runs:
        records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line]
        x = [r["transitions"] / 1e6 for r in records]
        for ax, (key, _) in zip(axes, PANELS):
            if key == "success_rate" and args.window > 1:
                pts = pooled_success(x, records, args.window)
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
