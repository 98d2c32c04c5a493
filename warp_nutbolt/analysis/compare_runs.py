"""Are two training runs bit-identical? Every non-timing field of metrics.jsonl and every tensor of
the final checkpoint compared exactly: the check a refactor that must not change behaviour
passes.

    python -m warp_nutbolt.analysis.compare_runs RUN_A RUN_B [--out result.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.learners.ppo.trainer import TIMING_FIELDS as TIMING


def _tensors(x, path=""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _tensors(v, f"{path}/{k}")
    elif isinstance(x, torch.Tensor):
        yield path, x


def compare(a: Path, b: Path) -> dict:
    ma = [json.loads(line) for line in (a / "metrics.jsonl").read_text().splitlines() if line.strip()]
    mb = [json.loads(line) for line in (b / "metrics.jsonl").read_text().splitlines() if line.strip()]
    metric_diffs = [f"iteration {x.get('iteration')}: {k}" for x, y in zip(ma, mb) for k in sorted(set(x) | set(y)) if k not in TIMING and x.get(k) != y.get(k)]
    ca = dict(_tensors(torch.load(a / "checkpoints" / "latest.pt", weights_only=True)))
    cb = dict(_tensors(torch.load(b / "checkpoints" / "latest.pt", weights_only=True)))
    tensor_diffs = sorted(k for k in set(ca) | set(cb) if k not in ca or k not in cb or not torch.equal(ca[k], cb[k]))
    return {"runs": [str(a), str(b)], "iterations": [len(ma), len(mb)], "metric_fields_compared": len(ma[0]) - len(TIMING) if ma else 0,
            "checkpoint_tensors_compared": len(ca), "metric_differences": metric_diffs, "tensor_differences": tensor_diffs,
            "identical": len(ma) == len(mb) and not metric_diffs and not tensor_diffs}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 when the runs are identical, 1 when they differ."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="a training run's directory (metrics.jsonl, checkpoints/latest.pt)")
    ap.add_argument("b", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="also write the comparison as JSON here")
    args = ap.parse_args(argv)
    result = compare(args.a, args.b)
    text = json.dumps(result, indent=2) + "\n"
    if args.out:
        write_text_atomic(args.out, text)
    print(text, end="")
    return 0 if result["identical"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
