"""The numbers `train` prints when it ends, read from the run's metrics.jsonl.

One iteration's return and success are null when no episode ended in it, and its throughput
includes whatever that iteration alone paid (the first one compiles kernels), so the summary
pools the last iterations that ended episodes, weighted by their episode counts, and divides the
run's transitions by its summed iteration wall time.
"""

from __future__ import annotations

import json
from pathlib import Path

POOLED_ITERATIONS = 10
"""How many of the last episode-ending iterations the return and success are pooled over."""


def read_metrics(path: Path) -> list[dict]:
    """The records of a metrics.jsonl; a blank or torn line (a run killed mid-write) is skipped."""
    records = []
    if Path(path).exists():
        for line in Path(path).read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return records


def summarize(records: list[dict]) -> dict:
    """iteration, transitions, the pooled episode_return_mean / success_rate (and how many
    episodes they pool), and transitions_per_s over the whole run; None where nothing ran."""
    if not records:
        return {"iteration": 0, "transitions": 0, "episodes_pooled": 0, "episode_return_mean": None, "success_rate": None, "transitions_per_s": None}
    last = records[-1]
    ended = [r for r in records if r.get("episodes")][-POOLED_ITERATIONS:]
    episodes = sum(r["episodes"] for r in ended)
    wall = sum(r["rollout_s"] + r["update_s"] for r in records)
    summary = {
        "iteration": last["iteration"],
        "transitions": last["transitions"],
        "episodes_pooled": episodes,
        "episode_return_mean": sum(r["episode_return_mean"] * r["episodes"] for r in ended) / episodes if episodes else None,
        "success_rate": sum(r["success_rate"] * r["episodes"] for r in ended) / episodes if episodes else None,
        # Every iteration collects the same batch (worlds x rollout steps).
        "transitions_per_s": last["transitions"] / last["iteration"] * len(records) / wall if wall > 0 else None,
    }
    if "curriculum_stage" in last:
        summary["curriculum_stage"] = last["curriculum_stage"]
    return summary

