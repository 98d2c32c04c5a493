"""The results set aside for the device calls come back byte for byte, the plan's own inputs never
leave, and a checkout that is not clean, or that changed while they were out, is refused."""

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import gpu_slim_tree  # noqa: E402
from gpu_restage import tree_bytes  # noqa: E402
from gpu_slim_tree import aside, back, split_results  # noqa: E402


def make_checkout(root: Path) -> dict[str, bytes]:
    files = {
        "code.py": b"print(1)\n",
        "docs/results/run-a/metrics.jsonl": b"{}\n" * 5000,
        "docs/results/run-a/policies/start.pt": b"\x00\x01" * 300,
        "docs/results/run-b/resume/done.json": b"{}",
        "docs/results/run-b/resume/runs/x/metrics.jsonl": b"{}\n" * 10,
        "docs/results/run-b/eval/eval.json": b"{}" * 4000,
    }
    for name, data in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    for cmd in (["init", "-q"], ["add", "."], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x"]):
        subprocess.run(["git", *cmd], cwd=root, check=True)
    return files


def test_aside_keeps_what_the_plan_reads_and_back_restores_the_rest(tmp_path, monkeypatch):
    root, store = tmp_path / "repo", tmp_path / "store"
    root.mkdir()
    files = make_checkout(root)
    reads = [root / "docs/results/run-a/policies/start.pt", root / "docs/results/run-b/resume"]
    kept, moved = split_results(root, [r.resolve() for r in reads])
    assert sorted(kept) == ["docs/results/run-a/policies/start.pt", "docs/results/run-b/resume/done.json", "docs/results/run-b/resume/runs/x/metrics.jsonl"]
    assert sorted(moved) == ["docs/results/run-a/metrics.jsonl", "docs/results/run-b/eval/eval.json"]
    whole = tree_bytes(root)
    monkeypatch.setattr(gpu_slim_tree, "plan_reads", lambda _root: [r.resolve() for r in reads])
    assert aside(root, store) == 2
    assert not (root / "docs/results/run-a/metrics.jsonl").exists()
    assert all((root / n).read_bytes() == files[n] for n in kept)
    assert tree_bytes(root) <= whole - len(files["docs/results/run-a/metrics.jsonl"]) - len(files["docs/results/run-b/eval/eval.json"])
    with pytest.raises(SystemExit, match="uncommitted changes"):  # a second aside while the first is out
        aside(root, store)
    assert back(root, store) == 2
    assert all((root / n).read_bytes() == data for n, data in files.items())
    assert subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, check=True).stdout == ""
    assert not store.exists()


def test_a_dirty_checkout_or_one_changed_meanwhile_is_refused(tmp_path, monkeypatch):
    root, store = tmp_path / "repo", tmp_path / "store"
    root.mkdir()
    make_checkout(root)
    monkeypatch.setattr(gpu_slim_tree, "plan_reads", lambda _root: [(root / "docs/results/run-b/resume").resolve()])
    (root / "code.py").write_text("print(2)\n")
    with pytest.raises(SystemExit, match="uncommitted changes"):
        aside(root, store)
    subprocess.run(["git", "checkout", "-q", "code.py"], cwd=root, check=True)
    aside(root, store)
    (root / "docs/results/run-b/resume/done.json").unlink()  # a kept file lost while the rest was out
    with pytest.raises(SystemExit, match="changed while the results were aside"):
        back(root, store)
    assert (store / "moved.txt").is_file()  # nothing was moved back: the store is intact
