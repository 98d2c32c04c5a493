"""The results release: every policy in docs/results/manifest.json is there, unchanged (sha256),
weights only, with the lineage and evaluation the manifest gives; every results path the docs
and code cite exists; committed results name no machine's absolute paths; the tree stays small."""

import hashlib
import json
import re
import subprocess
from pathlib import Path

import pytest

from warp_nutbolt.evaluation.trials import wilson_interval
from warp_nutbolt.io.checkpoint import POLICY_KEYS, load_checkpoint

ROOT = Path(__file__).parents[1]
MANIFEST = json.loads((ROOT / "docs/results/manifest.json").read_text())
POLICIES = MANIFEST["policies"]
MACHINE_PATH = re.compile(r"(?<![\w.])/(work|tmp|root|home)/")
CITED = re.compile(r"(?:docs|benchmarks|experiments)/results/[A-Za-z0-9_./-]*[A-Za-z0-9_/-]")


def tracked_files() -> list[Path]:
    try:
        names = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / n for n in names if n and (ROOT / n).is_file()]


def test_the_release_is_small_and_its_policies_have_distinct_names():
    names = [p["name"] for p in POLICIES]
    assert 0 < len(names) <= 15 and len(set(names)) == len(names)


@pytest.mark.parametrize("entry", POLICIES, ids=[p["name"] for p in POLICIES])
def test_each_released_policy_is_the_file_its_entry_describes(entry):
    path = ROOT / entry["file"]
    assert hashlib.sha256(path.read_bytes()).hexdigest() == entry["sha256"]
    state = load_checkpoint(path)
    assert set(state) <= set(POLICY_KEYS)  # weights, normalisers, config and counters: no optimiser
    assert state["lineage"] == entry["lineage"]
    assert state["config"]["variant"] == entry["variant"] and int(state["transitions"]) == entry["transitions"]
    evals = [json.loads((ROOT / p).read_text()) for p in entry["eval"]["paths"]]
    assert all(e["checkpoint"] == entry["file"] for e in evals)
    trials, successes = sum(e["trials"] for e in evals), sum(e["successes"] for e in evals)
    assert (trials, successes) == (entry["eval"]["trials"], entry["eval"]["successes"])
    assert entry["eval"]["wilson95"] == pytest.approx(list(wilson_interval(successes, trials)))
    assert entry["command"].startswith("warp-nutbolt train ") and f"--variant {entry['variant']}" in entry["command"]
    if state["config"].get("init_from"):
        assert state["config"]["init_from"] in {p["file"] for p in POLICIES}  # the parent is released too


def test_every_results_path_the_docs_and_code_cite_exists():
    missing = []
    for f in tracked_files():
        if f.suffix not in (".md", ".py", ".toml"):
            continue
        for cited in CITED.findall(f.read_text(errors="replace")):
            if not (ROOT / cited).exists():
                missing.append(f"{f.relative_to(ROOT)}: {cited}")
    assert not missing, "\n".join(missing)


def test_committed_results_name_no_machine_path():
    found = []
    for f in tracked_files():
        rel = f.relative_to(ROOT).as_posix()
        if rel.startswith(("docs/results/", "benchmarks/results/", "experiments/results/")) and f.suffix in (".json", ".md", ".txt", ".log"):
            found += [f"{rel}: {m.group(0)}" for m in MACHINE_PATH.finditer(f.read_text(errors="replace"))]
    for entry in POLICIES:
        config = json.dumps(load_checkpoint(ROOT / entry["file"])["config"])
        found += [f"{entry['file']}: {m.group(0)}" for m in MACHINE_PATH.finditer(config)]
    assert not found, "\n".join(found[:20])


def test_the_tracked_tree_stays_under_twenty_megabytes():
    assert sum(f.stat().st_size for f in tracked_files()) <= 20_000_000
