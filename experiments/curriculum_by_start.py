"""A run's curriculum episodes and successes by start state, in windows of iterations.

metrics.jsonl logs, per iteration, the ended episodes that judged the curriculum by the state
they started in (`curriculum_start/{kind}/episodes` and `.../success_rate`,
kernels/curriculum_count.py); this sums them over windows, as docs/reproduction.md's tables show them.

Usage: python experiments/curriculum_by_start.py METRICS.jsonl[.gz] [--first 102] [--window 51]
"""

from __future__ import annotations

import argparse
import gzip
import json
from pathlib import Path

from warp_nutbolt.kernels.curriculum_count import START_KINDS


def windows(rows: list[dict], first: int, width: int) -> list[dict]:
    last = max(r["iteration"] for r in rows)
    out = []
    for lo in range(first, last + 1, width):
        hi = lo + width - 1
        inside = [r for r in rows if lo <= r["iteration"] <= hi]
        row = {"iterations": (lo, min(hi, last)), "stages": sorted({r["curriculum_stage"] for r in inside})}
        for kind in START_KINDS:
            episodes = successes = 0
            for r in inside:
                n = r.get(f"curriculum_start/{kind}/episodes") or 0
                rate = r.get(f"curriculum_start/{kind}/success_rate")
                episodes += n
                successes += round(n * rate) if rate is not None else 0
            row[kind] = (successes, episodes)
        out.append(row)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("metrics", type=Path)
    ap.add_argument("--first", type=int, default=0, help="first iteration of the first window")
    ap.add_argument("--window", type=int, default=51, help="iterations per window")
    args = ap.parse_args()
    opener = gzip.open if args.metrics.suffix == ".gz" else open
    with opener(args.metrics, "rt") as f:
        rows = [json.loads(line) for line in f if line.strip()]
    print("| iterations | stages | " + " | ".join(START_KINDS) + " |")
    print("|---|---|" + "---:|" * len(START_KINDS))
    for w in windows(rows, args.first, args.window):
        cells = [f"{s} of {e} ({100 * s / e:.0f}%)" if e else "-" for s, e in (w[k] for k in START_KINDS)]
        lo, hi = w["iterations"]
        print(f"| {lo}-{hi} | {','.join(map(str, w['stages']))} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
