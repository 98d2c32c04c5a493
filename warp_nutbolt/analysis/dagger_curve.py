"""A DAgger run's learning curve from its dagger.json: each round's episode success against the
run's transitions and wall time, and when the actor's own episodes first reached 50% and 90%.

A round with beta > 0 mixes the expert's actions into the episodes, so its success is not the
actor's; only the beta-0 rounds are (learners/imitation/dagger.py). Both are plotted, marked apart, and the
thresholds are read from the beta-0 rounds alone. The rounds' episodes carry DART's action noise
when the run used it: a held-out evaluation of the mean action is the result to quote.

Usage: python -m warp_nutbolt.analysis.dagger_curve RUN_DIR --out curve.png [--json curve.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from warp_nutbolt.config.task import TaskConfig
from warp_nutbolt.io.atomic_write import write_text_atomic


def curve(run: Path) -> dict:
    """Per round: transitions and seconds so far, success, whether the actor played alone."""
    log = json.loads((run / "dagger.json").read_text())
    steps = TaskConfig().episode_length  # every round plays the paper's 700-step episodes
    rows, transitions, seconds = [], 0, 0.0
    for r in log["rounds"]:
        transitions += steps * log["worlds"]
        seconds += r["seconds"]
        rows.append({"round": r["round"], "transitions": transitions, "seconds": round(seconds, 1), "success_rate": r["success_rate"], "own": r["beta"] == 0.0, "kept": r["kept"]})
    first = {}
    for threshold in (0.5, 0.9):
        hit = next((row for row in rows if row["own"] and row["success_rate"] is not None and row["success_rate"] >= threshold), None)
        first[f"{threshold:.0%}"] = None if hit is None else {k: hit[k] for k in ("round", "transitions", "seconds")}
    return {"run": str(run), "worlds": log["worlds"], "action_noise": log["action_noise"], "rounds": rows, "first_own_round_at": first}


def plot(data: dict, out: Path) -> None:
    rows = data["rounds"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for own, style, label in ((False, "o", "expert mixed in (beta > 0)"), (True, "s", "actor alone (beta 0)")):
        pts = [r for r in rows if r["own"] == own and r["success_rate"] is not None]
        ax.plot([r["transitions"] for r in pts], [r["success_rate"] for r in pts], style, label=label)
    ax.plot([r["transitions"] for r in rows], [r["success_rate"] or 0.0 for r in rows], "-", color="grey", lw=0.8)
    ax.set_xlabel("transitions (DAgger rounds)")
    ax.set_ylabel("episodes that reached C")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"DAgger, {data['worlds']} worlds, action noise {data['action_noise']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path, help="a run directory holding dagger.json")
    ap.add_argument("--out", type=Path, required=True, help="the PNG to write")
    ap.add_argument("--json", type=Path, default=None, help="also write the curve's numbers here")
    args = ap.parse_args(argv)
    if not (args.run / "dagger.json").is_file():
        ap.error(f"{args.run}: no dagger.json; pass the directory of a `train --dagger` run")
    data = curve(args.run)
    plot(data, args.out)
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(data, indent=2) + "\n")
    print(json.dumps(data["first_own_round_at"]))


if __name__ == "__main__":
    main()
