"""Held-out success of policies evaluated on the same trials, compared trial by trial.

Every evaluation of a Table I policy plays the same seeded trials (`eval --seed 700000`), so two
policies are compared on the trials only one of them solves (exact McNemar), not on two
independent rates. Each --cell names a variant, the training seed of its policy and its eval
folder; a variant trained at several seeds is compared with another over the seeds both have,
their discordant trials pooled across the seeds (a stratified exact McNemar: within a seed the
two policies face the same trials, and the seeds add evidence instead of being averaged away).
A policy that is the same at every seed (an imitated start: give its eval folder at each seed)
is compared with the others seed by seed, and two such policies only once. The pooled p is
conditional on the trained policies, and every seed replays the same held-out trials, so where
the same hard trials decide at every seed it overstates the evidence about training seeds: read
it beside the per-seed table, whose direction is what a new seed would be expected to repeat.

    python -m warp_nutbolt.analysis.paired_success --cell rt-ir 0 A/rt-ir/eval-600 --cell rt-ir 1 B/rt-ir/eval-600 \
        --cell ppo 0 A/ppo/eval-600 --cell ppo 1 B/ppo/eval-600 --out DIR

An EVAL_DIR may join several evaluations of the same policy on disjoint blocks of trials with
commas (`A/eval-700000,A/eval-700100`): their trials are concatenated in that order, so a policy
is compared over more trials than one evaluation holds. Every cell must then give the same
blocks.

Each pair's p is also Holm-adjusted over a family of pairs (`p_holm`): every pair computed, or
with `--holm-among V ...` only the pairs of those variants (e.g. the five variants at one budget,
leaving out the starts and other budgets given for context); pairs outside the family get null.
A pair differs at level alpha past the correction when its `p_holm` is below alpha.

writes DIR/paired.json and DIR/paired.md. The per-seed successes are Wilson intervals over 100
trials each; the sum over seeds is not a rate over independent trials (the trials repeat), so it
gets no interval.
"""

from __future__ import annotations

import argparse
import json
import sys
from itertools import combinations
from math import comb
from pathlib import Path

from warp_nutbolt.evaluation.trials import wilson_interval
from warp_nutbolt.io.atomic_write import write_text_atomic


class PairingError(ValueError):
    """An evaluation that cannot be compared: missing, or of other trials than the rest."""


def exact_mcnemar(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p: under the null each discordant trial is a fair coin."""
    n = only_first + only_second
    if n == 0:
        return 1.0
    k = min(only_first, only_second)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n)


def holm_adjusted(p_values: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: the i-th smallest of m is
    (m - i + 1) times its p, kept at least the adjusted p before it and at most 1."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    adjusted, running = [0.0] * len(p_values), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def read_trials(directory: Path) -> dict:
    """One evaluation's per-trial successes and what decides whether two of them are comparable."""
    path = directory / "eval.json"
    if not path.is_file():
        raise PairingError(f"{path} does not exist: give an eval folder (warp-nutbolt eval --out)")
    e = json.loads(path.read_text())
    return {
        "eval": str(directory),
        "successes": [bool(t["success"]) for t in e["per_trial"]],
        "trials_key": (e["seed"], e["trials"], e["time_limit_s"], e["start"], e.get("thread")),
        "separation_s": e["separation_time_s"],
        "separations": [t["separation_time_s"] for t in e["per_trial"] if t.get("separation_time_s") is not None],
    }


def read_blocks(directories: list[Path]) -> dict:
    """Evaluations of one policy on disjoint blocks of trials, as one: their trials concatenated."""
    blocks = [read_trials(d) for d in directories]
    if len(blocks) == 1:
        return blocks[0]
    spans = sorted((b["trials_key"][0], b["trials_key"][0] + b["trials_key"][1], b["eval"]) for b in blocks)
    for (lo, hi, first), (lo2, _, second) in zip(spans, spans[1:]):
        if lo2 < hi:
            raise PairingError(f"{first} and {second} share trials (seeds {lo2}-{hi - 1}): join evaluations of disjoint seed blocks")
    if len({b["trials_key"][2:] for b in blocks}) > 1:
        raise PairingError(f"{', '.join(b['eval'] for b in blocks)}: blocks of one cell must share the limit, start and thread")
    separations = [s for b in blocks for s in b["separations"]]
    return {
        "eval": ",".join(b["eval"] for b in blocks),
        "successes": [s for b in blocks for s in b["successes"]],
        "trials_key": tuple(b["trials_key"] for b in blocks),
        "separation_s": sum(separations) / len(separations) if separations else None,
        "separations": separations,
    }


def check_same_trials(cells: dict[tuple[str, int], dict]) -> None:
    keys = {c["trials_key"] for c in cells.values()}
    if len(keys) > 1:
        raise PairingError(
            f"the evaluations played different trials (seed, trials, limit, start, thread): {sorted(keys, key=str)};"
            " evaluate every policy with the same --seed, --trials, limit and start"
        )


def compare(cells: dict[tuple[str, int], dict], holm_among: list[str] | None = None) -> dict:
    """Per-variant successes, and each pair's discordant trials pooled over their common seeds,
    with the exact McNemar p, Holm-adjusted over the pairs of `holm_among` (default: all)."""
    variants = list(dict.fromkeys(v for v, _ in cells))
    summary: dict = {"variants": {}, "pairs": []}
    for v in variants:
        per_seed = {}
        for (name, seed), c in cells.items():
            if name == v:
                s, n = sum(c["successes"]), len(c["successes"])
                per_seed[seed] = {"successes": s, "trials": n, "wilson95": list(wilson_interval(s, n)), "separation_s": c["separation_s"], "eval": c["eval"]}
        summary["variants"][v] = {"per_seed": per_seed, "sum": sum(p["successes"] for p in per_seed.values()), "of": sum(p["trials"] for p in per_seed.values())}
    for a, b in combinations(variants, 2):
        seeds = sorted(set(summary["variants"][a]["per_seed"]) & set(summary["variants"][b]["per_seed"]))
        if not seeds:
            continue
        # A start is one evaluation given at every seed: the same two evaluations count once.
        first_seed_of_pair = {}
        for s in seeds:
            first_seed_of_pair.setdefault((cells[(a, s)]["eval"], cells[(b, s)]["eval"]), s)
        by_seed = {}
        for s in first_seed_of_pair.values():
            x, y = cells[(a, s)]["successes"], cells[(b, s)]["successes"]
            by_seed[s] = [sum(p and not q for p, q in zip(x, y)), sum(q and not p for p, q in zip(x, y))]
        first, second = sum(f for f, _ in by_seed.values()), sum(g for _, g in by_seed.values())
        summary["pairs"].append({"first": a, "second": b, "seeds": list(by_seed), "only_first": first, "only_second": second, "p": exact_mcnemar(first, second), "by_seed": by_seed})
    family = [p for p in summary["pairs"] if holm_among is None or (p["first"] in holm_among and p["second"] in holm_among)]
    for pair, adjusted in zip(family, holm_adjusted([p["p"] for p in family])):
        pair["p_holm"] = adjusted
    for pair in summary["pairs"]:
        pair.setdefault("p_holm", None)
    summary["holm_family"] = {"variants": holm_among if holm_among is not None else variants, "pairs": len(family)}
    return summary


def markdown(summary: dict) -> str:
    seeds = sorted({s for v in summary["variants"].values() for s in v["per_seed"]})
    lines = ["| variant | " + " | ".join(f"seed {s}" for s in seeds) + " | sum |", "|---|" + "---|" * (len(seeds) + 1)]
    for v, row in summary["variants"].items():
        cells = []
        for s in seeds:
            p = row["per_seed"].get(s)
            cells.append(f"{p['successes']} ({100 * p['wilson95'][0]:.0f}-{100 * p['wilson95'][1]:.0f}%)" if p else "-")
        lines.append(f"| {v} | " + " | ".join(cells) + f" | {row['sum']} of {row['of']} |")
    family = summary["holm_family"]
    lines += [
        "", f"| pair | seeds | only the first / only the second | exact McNemar p | Holm-adjusted p (over {family['pairs']} pairs) |", "|---|---|---|---|---|",
    ]  # fmt: skip
    for p in summary["pairs"]:
        holm = "-" if p["p_holm"] is None else f"{p['p_holm']:.2g}"
        lines.append(f"| {p['first']} vs {p['second']} | {', '.join(map(str, p['seeds']))} | {p['only_first']} / {p['only_second']} | {p['p']:.2g} | {holm} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--cell", nargs=3, action="append", required=True, metavar=("VARIANT", "SEED", "EVAL_DIR"),
        help="a policy: its variant, training seed and eval folder (or folders of disjoint trial blocks, joined with commas)",
    )  # fmt: skip
    ap.add_argument("--out", type=Path, required=True, help="folder for paired.json and paired.md")
    ap.add_argument("--holm-among", nargs="+", metavar="VARIANT", default=None,
                    help="Holm-correct over the pairs of these variants only (default: over every pair)")
    args = ap.parse_args(argv)
    cells: dict[tuple[str, int], dict] = {}
    for variant, seed, directory in args.cell:
        try:
            key = (variant, int(seed))
        except ValueError:
            ap.error(f"--cell {variant} {seed} {directory}: the seed must be an integer")
        if key in cells:
            ap.error(f"--cell {variant} {seed} is given twice: one evaluation per variant and seed")
        try:
            cells[key] = read_blocks([Path(d) for d in directory.split(",")])
        except PairingError as e:
            ap.error(str(e))
    try:
        check_same_trials(cells)
    except PairingError as e:
        ap.error(str(e))
    unknown = sorted(set(args.holm_among or ()) - {v for v, _ in cells})
    if unknown:
        ap.error(f"--holm-among names {', '.join(unknown)}, which no --cell gives: name variants given with --cell")
    summary = compare(cells, args.holm_among)
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "paired.json", json.dumps(summary, indent=1) + "\n")
    table = markdown(summary)
    write_text_atomic(args.out / "paired.md", table)
    print(table, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
