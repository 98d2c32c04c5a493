"""The tools over finished runs (warp_nutbolt/analysis/): numbers a reader can check by hand."""

import json
from pathlib import Path

import pytest
import torch

from warp_nutbolt.analysis import compare_runs, dagger_curve, eval_curve, plot_training
from warp_nutbolt.evaluation.trials import wilson_interval


def write_run(directory: Path, rewards: list[float], weight: float, seconds: float) -> Path:
    (directory / "checkpoints").mkdir(parents=True)
    lines = [json.dumps({"iteration": k + 1, "reward_mean": r, "rollout_s": seconds}) for k, r in enumerate(rewards)]
    (directory / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    torch.save({"agent": {"w": torch.tensor([weight, 2.0])}, "iteration": len(rewards)}, directory / "checkpoints" / "latest.pt")
    return directory


def test_compare_runs_ignores_timing_and_names_what_differs(tmp_path, capsys):
    a = write_run(tmp_path / "a", [1.0, 2.0], 0.5, seconds=1.0)
    b = write_run(tmp_path / "b", [1.0, 2.0], 0.5, seconds=9.0)  # only the wall time differs
    assert "rollout_s" in compare_runs.TIMING
    assert compare_runs.main([str(a), str(b), "--out", str(tmp_path / "same.json")]) == 0
    assert json.loads((tmp_path / "same.json").read_text())["identical"] is True
    c = write_run(tmp_path / "c", [1.0, 2.5], 0.25, seconds=1.0)
    result = compare_runs.compare(a, c)
    assert not result["identical"] and result["metric_differences"] == ["iteration 2: reward_mean"]
    assert result["tensor_differences"] == ["/agent/w"] and result["checkpoint_tensors_compared"] == 1
    assert compare_runs.main([str(a), str(c)]) == 1
    capsys.readouterr()


def write_eval(directory: Path, successes: int, trials: int) -> Path:
    directory.mkdir(parents=True)
    lo, hi = wilson_interval(successes, trials)
    (directory / "eval.json").write_text(json.dumps({"successes": successes, "trials": trials, "success_rate_wilson95": [lo, hi]}))
    return directory


def test_eval_curve_sorts_each_runs_points_and_keeps_their_intervals(tmp_path):
    late, early = write_eval(tmp_path / "late", 90, 100), write_eval(tmp_path / "early", 40, 100)
    out = tmp_path / "curve.png"
    assert eval_curve.main(["--point", "rt-ir", "307200", str(late), "--point", "rt-ir", "0", str(early), "--out", str(out)]) == 0
    runs = json.loads(out.with_suffix(".json").read_text())
    assert [p["transitions"] for p in runs["rt-ir"]] == [0, 307200]
    assert [p["successes"] for p in runs["rt-ir"]] == [40, 90]
    assert runs["rt-ir"][1]["wilson95"] == pytest.approx(list(wilson_interval(90, 100)))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_training_pools_success_over_windows_of_iterations(tmp_path):
    """Two windows of two iterations: (1 of 2 + 3 of 4) / 6 and (0 of 0 + 2 of 2) / 2."""
    records = [{"episodes": 2, "success_rate": 0.5}, {"episodes": 4, "success_rate": 0.75}, {"episodes": 0, "success_rate": None}, {"episodes": 2, "success_rate": 1.0}]
    pts = plot_training.pooled_success([0.1, 0.2, 0.3, 0.4], records, window=2)
    assert pts == [(0.2, pytest.approx(4 / 6)), (0.4, pytest.approx(1.0))]
    run = tmp_path / "run"
    run.mkdir()
    lines = [{"transitions": 512 * (k + 1), "episode_return_mean": float(k), "success_rate": r["success_rate"], "episodes": r["episodes"]} for k, r in enumerate(records)]
    (run / "metrics.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    plot_training.main([str(run), "--out", str(tmp_path / "curves.png"), "--panels", "learning", "--window", "2"])
    assert (tmp_path / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_training_pools_a_start_kinds_success_by_its_own_episodes(tmp_path):
    """Held starts: (0 of 3 + 2 of 4) / 7 in the first window, none ended in the second; an
    iteration whose count is missing (logged before the split by start existed) counts none."""
    key = "curriculum_start/held/success_rate"
    records = [{key: 0.0, "curriculum_start/held/episodes": 3}, {key: 0.5, "curriculum_start/held/episodes": 4}, {key: None, "curriculum_start/held/episodes": 0}, {}]
    assert plot_training.pooled_success([1.0, 2.0, 3.0, 4.0], records, 2, key) == [(2.0, pytest.approx(2 / 7))]
    chained = plot_training.transitions_axes([[{"transitions": 1e6}, {"transitions": 2e6}], [{"transitions": 5e5}]], chain=True)
    assert chained == [[1.0, 2.0], [2.5]]
    first, second = tmp_path / "first", tmp_path / "second"
    for run in (first, second):
        run.mkdir()
        (run / "metrics.jsonl").write_text("\n".join(json.dumps({"transitions": 100 * (k + 1), **r}) for k, r in enumerate(records)) + "\n")
    plot_training.main([str(first), str(second), "--out", str(tmp_path / "c.png"), "--panels", "curriculum", "--window", "2", "--chain"])
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dagger_curve_counts_transitions_per_round_and_the_first_own_success(tmp_path, capsys):
    """Each round plays one 700-step episode per world: 16 worlds add 11,200 transitions."""
    rounds = [
        {"round": 1, "seconds": 10.0, "success_rate": 0.0, "beta": 1.0, "kept": False},
        {"round": 2, "seconds": 12.0, "success_rate": 0.6, "beta": 0.0, "kept": False},
        {"round": 3, "seconds": 11.0, "success_rate": 0.95, "beta": 0.0, "kept": True},
    ]
    (tmp_path / "dagger.json").write_text(json.dumps({"worlds": 16, "action_noise": 0.02, "rounds": rounds}))
    data = dagger_curve.curve(tmp_path)
    assert [r["transitions"] for r in data["rounds"]] == [11200, 22400, 33600]
    assert [r["seconds"] for r in data["rounds"]] == [10.0, 22.0, 33.0]
    dagger_curve.main([str(tmp_path), "--out", str(tmp_path / "dagger.png"), "--json", str(tmp_path / "curve.json")])
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first == json.loads((tmp_path / "curve.json").read_text())["first_own_round_at"]
