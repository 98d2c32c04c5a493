"""Held-out success against training transitions: each run's evaluations (eval.json) as points
with their Wilson 95% intervals, one line per run; the numbers go to a JSON beside the PNG.

    python -m warp_nutbolt.analysis.eval_curve --point rt-ir 0 START_EVAL --point rt-ir 76800 EVAL_150 ... --out curve.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from warp_nutbolt.io.atomic_write import atomic_file, write_text_atomic


def read_points(points: list[list[str]]) -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {}
    for name, transitions, directory in points:
        e = json.loads((Path(directory) / "eval.json").read_text())
        lo, hi = e["success_rate_wilson95"]
        runs.setdefault(name, []).append(
            {"transitions": int(transitions), "successes": e["successes"], "trials": e["trials"], "wilson95": [lo, hi], "eval": str(directory)}
        )
    for pts in runs.values():
        pts.sort(key=lambda p: p["transitions"])
    return runs


def plot(runs: dict[str, list[dict]], out: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    for k, (name, pts) in enumerate(runs.items()):
        x = [p["transitions"] / 1e6 + 0.002 * (k - len(runs) / 2) for p in pts]  # offset so the bars do not overlap
        y = [p["successes"] / p["trials"] for p in pts]
        err = [[yi - p["wilson95"][0] for yi, p in zip(y, pts)], [p["wilson95"][1] - yi for yi, p in zip(y, pts)]]
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=name)
    ax.set_xlabel("training transitions [M]")
    ax.set_ylabel("held-out success (Wilson 95%)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    with atomic_file(out, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--point", nargs=3, action="append", required=True, metavar=("RUN", "TRANSITIONS", "EVAL_DIR"))
    ap.add_argument("--out", type=Path, required=True, help="PNG; its numbers go to the same name with .json")
    ap.add_argument("--title", default="held-out success")
    a = ap.parse_args(argv)
    runs = read_points(a.point)
    plot(runs, a.out, a.title)
    write_text_atomic(a.out.with_suffix(".json"), json.dumps(runs, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
