"""Trial-by-trial comparison of evaluations: the exact McNemar p against its closed form, the
discordant trials pooled across training seeds, and evaluations of different trials refused."""

import json
from math import comb
from pathlib import Path

import pytest

from warp_nutbolt.analysis.paired_success import exact_mcnemar, holm_adjusted, main


def write_eval(directory: Path, successes: list[bool], seed: int = 700000, limit: float = 35.0) -> Path:
    directory.mkdir(parents=True)
    per_trial = [{"trial": i, "success": s} for i, s in enumerate(successes)]
    e = {"seed": seed, "trials": len(successes), "time_limit_s": limit, "start": "paper", "thread": "helix", "separation_time_s": 20.0, "per_trial": per_trial}
    (directory / "eval.json").write_text(json.dumps(e))
    return directory


def test_exact_mcnemar_closed_form():
    # 1 trial against 15: p = 2 (C(16,0) + C(16,1)) / 2^16; 14 against 0: 2 / 2^14.
    assert exact_mcnemar(1, 15) == pytest.approx(2 * 17 / 2**16)
    assert exact_mcnemar(14, 0) == pytest.approx(2 / 2**14)
    assert exact_mcnemar(9, 1) == pytest.approx(2 * (comb(10, 0) + comb(10, 1)) / 2**10)
    assert exact_mcnemar(5, 5) == 1.0 and exact_mcnemar(0, 0) == 1.0
    assert exact_mcnemar(3, 7) == exact_mcnemar(7, 3)


def test_holm_adjusted_closed_form():
    # m = 4, sorted p 0.01, 0.02, 0.03, 0.04: 4 x 0.01, 3 x 0.02, 2 x 0.03 -> 0.06 (kept at
    # least the one before), 1 x 0.04 -> 0.06; returned in the order given.
    assert holm_adjusted([0.03, 0.01, 0.04, 0.02]) == pytest.approx([0.06, 0.04, 0.06, 0.06])
    assert holm_adjusted([0.5, 0.4]) == pytest.approx([0.8, 0.8]) and holm_adjusted([0.9, 0.9, 0.9]) == [1.0, 1.0, 1.0]
    assert holm_adjusted([]) == []


def test_holm_family_is_every_pair_or_the_named_variants(tmp_path):
    # a solves trials 0-19 of 20, b 0-9, c 0-14, s (a start) none: raw p from exact McNemar.
    t = 20
    ev = {name: write_eval(tmp_path / name, [i < k for i in range(t)]) for name, k in (("a", 20), ("b", 10), ("c", 15), ("s", 0))}
    cells = [x for name, d in ev.items() for x in ("--cell", name, "0", str(d))]
    main([*cells, "--out", str(tmp_path / "all")])
    pairs = json.loads((tmp_path / "all" / "paired.json").read_text())["pairs"]
    assert len(pairs) == 6
    assert [p["p_holm"] for p in pairs] == pytest.approx(holm_adjusted([p["p"] for p in pairs]))
    main([*cells, "--holm-among", "a", "b", "c", "--out", str(tmp_path / "three")])
    summary = json.loads((tmp_path / "three" / "paired.json").read_text())
    by_pair = {(p["first"], p["second"]): p for p in summary["pairs"]}
    assert by_pair[("a", "s")]["p_holm"] is None and summary["holm_family"]["pairs"] == 3
    # a vs b: 10 / 0, p = 2 / 2^10, the smallest of the three: times 3.
    assert by_pair[("a", "b")]["p_holm"] == pytest.approx(3 * 2 / 2**10)
    assert "| a vs b | 0 | 10 / 0 | 0.002 | 0.0059 |" in (tmp_path / "three" / "paired.md").read_text()


def test_holm_among_an_unknown_variant_exits_2(tmp_path, capsys):
    a = write_eval(tmp_path / "a", [True, False])
    b = write_eval(tmp_path / "b", [False, True])
    with pytest.raises(SystemExit) as e:
        main(["--cell", "a", "0", str(a), "--cell", "b", "0", str(b), "--holm-among", "a", "peb", "--out", str(tmp_path / "out")])
    assert e.value.code == 2 and "peb" in capsys.readouterr().err


def test_discordant_trials_pool_across_seeds(tmp_path):
    # Seed 0: a solves trials 0-5, b trials 0-1 and 6 -> 4 / 1. Seed 1: a 0-2, b 0-5 -> 0 / 3.
    t = 10
    a0 = write_eval(tmp_path / "a0", [i < 6 for i in range(t)])
    b0 = write_eval(tmp_path / "b0", [i < 2 or i == 6 for i in range(t)])
    a1 = write_eval(tmp_path / "a1", [i < 3 for i in range(t)])
    b1 = write_eval(tmp_path / "b1", [i < 6 for i in range(t)])
    out = tmp_path / "out"
    assert main(["--cell", "a", "0", str(a0), "--cell", "b", "0", str(b0), "--cell", "a", "1", str(a1), "--cell", "b", "1", str(b1), "--out", str(out)]) == 0
    summary = json.loads((out / "paired.json").read_text())
    assert summary["variants"]["a"]["sum"] == 9 and summary["variants"]["b"]["sum"] == 9
    (pair,) = summary["pairs"]
    assert (pair["only_first"], pair["only_second"]) == (4, 4)
    assert pair["by_seed"] == {"0": [4, 1], "1": [0, 3]}
    assert pair["p"] == 1.0
    assert "| a vs b | 0, 1 | 4 / 4 | 1 |" in (out / "paired.md").read_text()


def test_a_start_given_at_every_seed_counts_once(tmp_path):
    # Two fixed starts given at seeds 0 and 1: their 2 / 1 split is counted once, not twice;
    # a trained policy against a start still pools over both seeds.
    t = 6
    s = write_eval(tmp_path / "s", [i < 3 for i in range(t)])
    u = write_eval(tmp_path / "u", [i in (0, 3) for i in range(t)])
    p0 = write_eval(tmp_path / "p0", [True] * t)
    p1 = write_eval(tmp_path / "p1", [False] * t)
    cells = []
    for seed, policy in ((0, p0), (1, p1)):
        cells += ["--cell", "start", str(seed), str(s), "--cell", "other-start", str(seed), str(u), "--cell", "ppo", str(seed), str(policy)]
    main([*cells, "--out", str(tmp_path / "out")])
    pairs = {(p["first"], p["second"]): p for p in json.loads((tmp_path / "out" / "paired.json").read_text())["pairs"]}
    starts = pairs[("start", "other-start")]
    assert (starts["only_first"], starts["only_second"], starts["seeds"]) == (2, 1, [0])
    trained = pairs[("start", "ppo")]
    assert (trained["only_first"], trained["only_second"], trained["seeds"]) == (3, 3, [0, 1])


def test_different_trials_are_refused(tmp_path, capsys):
    a = write_eval(tmp_path / "a", [True, False])
    b = write_eval(tmp_path / "b", [True, True], limit=25.0)
    with pytest.raises(SystemExit) as e:
        main(["--cell", "a", "0", str(a), "--cell", "b", "0", str(b), "--out", str(tmp_path / "out")])
    assert e.value.code == 2 and "different trials" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_misuse_exits_2(tmp_path):
    a = write_eval(tmp_path / "a", [True])
    with pytest.raises(SystemExit) as e:
        main(["--cell", "a", "zero", str(a), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["--cell", "a", "0", str(a), "--cell", "a", "0", str(a), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["--cell", "a", "0", str(tmp_path / "missing"), "--out", str(tmp_path / "out")])
    assert e.value.code == 2


def test_disjoint_trial_blocks_of_a_policy_join_and_overlapping_ones_are_refused(tmp_path, capsys):
    # Block 700000 (4 trials): a solves 0-2, b 0 -> 2 / 0. Block 700004: a solves 0, b 0-3 -> 0 / 3.
    a = [write_eval(tmp_path / "a-0", [i < 3 for i in range(4)]), write_eval(tmp_path / "a-4", [i == 0 for i in range(4)], seed=700004)]
    b = [write_eval(tmp_path / "b-0", [i == 0 for i in range(4)]), write_eval(tmp_path / "b-4", [True] * 4, seed=700004)]
    out = tmp_path / "out"
    assert main(["--cell", "a", "0", f"{a[0]},{a[1]}", "--cell", "b", "0", f"{b[0]},{b[1]}", "--out", str(out)]) == 0
    summary = json.loads((out / "paired.json").read_text())
    assert summary["variants"]["a"]["per_seed"]["0"]["trials"] == 8
    assert (summary["variants"]["a"]["sum"], summary["variants"]["b"]["sum"]) == (4, 5)
    (pair,) = summary["pairs"]
    assert (pair["only_first"], pair["only_second"]) == (2, 3)
    # Blocks must be the same in every cell, and one cell's blocks must not share trials.
    with pytest.raises(SystemExit) as info:
        main(["--cell", "a", "0", f"{a[0]},{a[1]}", "--cell", "b", "0", str(b[0]), "--out", str(tmp_path / "x")])
    assert info.value.code == 2 and "played different trials" in capsys.readouterr().err
    overlap = write_eval(tmp_path / "a-2", [True] * 4, seed=700002)
    with pytest.raises(SystemExit) as info:
        main(["--cell", "a", "0", f"{a[0]},{overlap}", "--cell", "b", "0", f"{b[0]},{b[1]}", "--out", str(tmp_path / "y")])
    assert info.value.code == 2 and "share trials (seeds 700002-700003)" in capsys.readouterr().err
