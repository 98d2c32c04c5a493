"""Set the committed results the GPU plan does not read aside for the device calls, and put them back.

Every device call carries the whole working tree, and docs/results is most of it (49 of 50 MB on
2026-12-20): the staging then needs eleven calls of 13 MB where a 6 MB tree leaves room for three
of 59 MB. The plan reads only a few files under docs/results (its module-level paths under
RESULTS and gpu_call_setup.sh's RESUME_FROM), so `aside` moves every other tracked file under
docs/results to a folder outside the checkout, and `back` moves them home again byte for byte.
Between the two the checkout is not fit to commit (git sees the files as deleted): `aside`
refuses a tree with uncommitted changes and `back` refuses a tree that changed meanwhile, so
nothing half-moved is ever recorded.

    python benchmarks/gpu_slim_tree.py aside --to /tmp/results-aside
    python benchmarks/gpu_restage.py --spare 2.5        # parts for the slim tree
    ... the staging calls and the experiment ...
    python benchmarks/gpu_slim_tree.py back --to /tmp/results-aside
    python benchmarks/gpu_restage.py --spare 2.5        # parts for the whole tree again
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

MOVED_LIST = "moved.txt"


def git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout


def plan_reads(root: Path) -> list[Path]:
    """What the GPU plan loads from docs/results: its module-level paths there, and the run it
    restores onto a fresh machine (gpu_call_setup.sh's RESUME_FROM default)."""
    spec = importlib.util.spec_from_file_location("gpu_experiment", root / "benchmarks" / "gpu_experiment.py")
    plan = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = plan  # its dataclasses look their module up there
    spec.loader.exec_module(plan)
    results = (root / "docs" / "results").resolve()
    reads = [v for v in vars(plan).values() if isinstance(v, Path) and results in v.resolve().parents]
    setup = (root / "benchmarks" / "gpu_call_setup.sh").read_text()
    resume = setup.split("RESUME_FROM=${RESUME_FROM-", 1)[1].split("}", 1)[0]
    return sorted({p.resolve() for p in reads} | {(root / resume).resolve()})


def split_results(root: Path, reads: list[Path]) -> tuple[list[str], list[str]]:
    """Tracked files under docs/results: (kept, moved). A file is kept when it is one the plan
    reads or lies in a folder the plan reads."""
    kept, moved = [], []
    for name in git(root, "ls-files", "-z", "docs/results").split("\0"):
        if not name:
            continue
        path = (root / name).resolve()
        (kept if any(path == r or r in path.parents for r in reads) else moved).append(name)
    return kept, moved


def aside(root: Path, store: Path) -> int:
    if git(root, "status", "--porcelain", "--untracked-files=no"):
        raise SystemExit("the checkout has uncommitted changes: commit or stash them first, so that `back` can tell its own files")
    if store.exists() and any(store.iterdir()):
        raise SystemExit(f"{store} is not empty: an earlier `aside` may still be out; run `back --to {store}` first")
    kept, moved = split_results(root, plan_reads(root))
    missing = [n for n in kept if not (root / n).is_file()]
    if missing:
        raise SystemExit(f"the plan reads files that are not in the checkout: {', '.join(missing)}")
    store.mkdir(parents=True, exist_ok=True)
    for name in moved:
        (store / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(root / name), store / name)
    # Written last: a store with its list is one whose move finished.
    (store / MOVED_LIST).write_text("".join(f"{n}\n" for n in moved))
    return len(moved)


def back(root: Path, store: Path) -> int:
    listing = store / MOVED_LIST
    if not listing.is_file():
        raise SystemExit(f"{store} holds no finished `aside` ({MOVED_LIST} is missing)")
    moved = listing.read_text().splitlines()
    deleted = set(git(root, "ls-files", "-z", "--deleted").split("\0")) - {""}
    if deleted != set(moved):
        extra = sorted(deleted - set(moved))[:5]
        raise SystemExit(f"the checkout changed while the results were aside (deleted but not set aside: {extra}); put them back by hand")
    for name in moved:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(store / name), root / name)
    if git(root, "status", "--porcelain", "--untracked-files=no", "docs/results"):
        raise SystemExit("docs/results differs from the last commit after `back`: check `git status`")
    shutil.rmtree(store)
    return len(moved)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("action", choices=("aside", "back"))
    ap.add_argument("--to", type=Path, required=True, help="a folder outside the checkout that holds the results meanwhile")
    args = ap.parse_args(argv)
    root = Path(git(Path.cwd(), "rev-parse", "--show-toplevel").strip())
    store = args.to.resolve()
    if root in store.parents or store == root:
        ap.error(f"--to {args.to} lies inside the checkout, which would carry it along: pick a folder outside, such as /tmp/results-aside")
    count = aside(root, store) if args.action == "aside" else back(root, store)
    print(f"{args.action}: {count} files {'moved to' if args.action == 'aside' else 'back from'} {store}", file=sys.stderr)


if __name__ == "__main__":
    main()
