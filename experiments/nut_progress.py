"""How far the policies turned the nut, from eval per-step CSVs (beyond Table I).

While the nut is on the thread it sits on the bolt axis below point C, so the drop in its
nut-target distance is its rise: 2 mm (one pitch) per turn. Separation needs 19 mm.
Evaluations made since write `nut_rise_m` (from the nut's pose) into eval.json themselves; this
reads the per-step CSVs of the earlier GPU evaluations, which predate that field.
Usage: python experiments/nut_progress.py EVAL_DIR... --out progress.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def progress(per_step_csv: Path) -> dict:
    names = per_step_csv.open().readline().strip().split(",")
    data = np.loadtxt(per_step_csv, delimiter=",", skiprows=1)
    trials = int(data[:, 0].max()) + 1
    distance = data[:, names.index("nut_target")].reshape(trials, -1)
    rise_mm = 1000 * (distance[:, 0] - distance[:, -1])
    return {
        "trials": trials,
        "rise_mm_mean": float(rise_mm.mean()),
        "rise_mm_max": float(rise_mm.max()),
        "trials_rise_ge_2mm": int((rise_mm >= 2).sum()),
        "trials_rise_ge_5mm": int((rise_mm >= 5).sum()),
        "trials_lowered_ge_2mm": int((rise_mm <= -2).sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("dirs", type=Path, nargs="+")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    result = {d.name: progress(d / "per_step.csv") for d in args.dirs}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, r in result.items():
        print(f"{name:18s} rise mean {r['rise_mm_mean']:5.2f} mm  max {r['rise_mm_max']:5.2f}  >=2 mm {r['trials_rise_ge_2mm']:3d}  >=5 mm {r['trials_rise_ge_5mm']:3d}  lowered {r['trials_lowered_ge_2mm']:3d}")


if __name__ == "__main__":
    main()
