"""Learning curves of several runs side by side, from their metrics.jsonl.

Usage: python benchmarks/plot_training.py RUN_DIR... --out curves.png [--panels paper|learning]
Panels 'paper': episode return, the mean per-step r_IM and r_NT1 terms, and transitions/s.
Panels 'learning': episode return, success rate of the episodes that ended (from the curriculum's
start states), the phase metrics (both fingers on the nut, nut lifted into r_TL's band) and the
curriculum stage.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

PANEL_SETS = {
    "paper": (
        ("episode_return_mean", "episode return"),
        ("reward_term_mean/im", "mean r_IM per step"),
        ("reward_term_mean/nt1", "mean r_NT1 per step"),
        ("transitions_per_s", "transitions/s"),
    ),
    "learning": (
        ("episode_return_mean", "episode return"),
        ("success_rate", "success rate (episodes ended)"),
        ("phase/grasped", "fraction of steps grasped"),
        ("phase/lifted", "fraction of steps lifted"),
        ("curriculum_stage", "curriculum stage"),
    ),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--panels", choices=tuple(PANEL_SETS), default="paper")
    args = ap.parse_args()
    PANELS = PANEL_SETS[args.panels]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for run in args.runs:
        records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line]
        x = [r["transitions"] / 1e6 for r in records]
        for ax, (key, _) in zip(axes, PANELS):
            pts = [(xi, r[key]) for xi, r in zip(x, records) if r.get(key) is not None]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=run.name)
    for ax, (_, title) in zip(axes, PANELS):
        ax.set_title(title)
        ax.set_xlabel("transitions [M]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
