"""`warp-nutbolt table1`: the held-out rule between training worlds and trials, one small study
end to end, and a second call that goes on instead of training again."""

import json

import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.cli.table1 import check_seeds
from warp_nutbolt.config.sim import ConfigError


def test_training_worlds_must_miss_the_trials_and_each_other():
    # Seed s with 10 worlds simulates s..s+9; trials 500..599.
    check_seeds([0, 10, 20], worlds=10, eval_seed=500, eval_trials=100)
    check_seeds([600], worlds=10, eval_seed=500, eval_trials=100)
    with pytest.raises(ConfigError, match="meets the trials"):
        check_seeds([491], worlds=10, eval_seed=500, eval_trials=100)  # world 9 is trial 0
    with pytest.raises(ConfigError, match="meets the trials"):
        check_seeds([599], worlds=10, eval_seed=500, eval_trials=100)
    with pytest.raises(ConfigError, match="share worlds"):
        check_seeds([0, 9], worlds=10, eval_seed=500, eval_trials=100)
    with pytest.raises(ConfigError, match="repeats"):
        check_seeds([3, 3], worlds=1, eval_seed=500, eval_trials=100)


def test_a_small_study_trains_evaluates_tables_and_goes_on(tmp_path, capsys):
    out = tmp_path / "study"
    flags = ["table1", "--out", str(out), "--preset", "quick-cpu", "--worlds", "2", "--iterations", "1",
             "--variants", "ppo", "rt-ir", "--seeds", "100", "--eval-trials", "2", "--eval-seed", "900", "--no-progress"]  # fmt: skip
    assert main(flags) == 0
    study = json.loads((out / "study.json").read_text())
    assert list(study["runs"]) == ["seed-100/rt-ir", "seed-100/ppo"]  # the paper's order of variants
    for name, run in study["runs"].items():
        assert run["status"] == "trained" and run["iterations"] == 1
        assert run["lineage"]["seed"] == 100 and run["lineage"]["expert_actions"] is False
        e = json.loads((out / name / "eval" / "eval.json").read_text())
        assert (e["trials"], e["seed"], e["variant"]) == (2, 900, name.split("/")[1])
        assert json.loads((out / name / "config.json").read_text())["seed"] == 100
    assert (out / "seed-100" / "table.md").read_text().count("Task success rate") == 1
    paired = json.loads((out / "paired" / "paired.json").read_text())
    assert paired["holm_family"] == {"variants": ["rt-ir", "ppo"], "pairs": 1}
    capsys.readouterr()

    # The study's second run (after rt-ir, in the same process) is the run `train` gives alone.
    solo = tmp_path / "solo"
    assert main(["train", "--out", str(solo), "--preset", "quick-cpu", "--variant", "ppo", "--seed", "100", "--worlds", "2", "--iterations", "1", "--no-progress"]) == 0
    learned = [{k: v for k, v in json.loads(line).items() if k not in ("transitions_per_s", "update_fraction") and not k.endswith("_s")}
               for line in ((out / "seed-100" / "ppo" / "metrics.jsonl").read_text(), (solo / "metrics.jsonl").read_text())]  # fmt: skip
    assert learned[0] == learned[1] and "episode_return_mean" in learned[0]
    capsys.readouterr()

    metrics_before = (out / "seed-100" / "ppo" / "metrics.jsonl").read_text()
    assert main(flags) == 0
    study = json.loads((out / "study.json").read_text())
    assert {r["status"] for r in study["runs"].values()} == {"trained before"}
    assert (out / "seed-100" / "ppo" / "metrics.jsonl").read_text() == metrics_before

    with pytest.raises(SystemExit) as e:
        main([*flags[:8], "2", *flags[9:]])  # --iterations 2: another study
    assert e.value.code == 2 and "other iterations" in capsys.readouterr().err

    # A later call with another seed adds its runs; the pairing covers both calls' runs.
    more = [*flags[:9], "--variants", "rt-ir", "--seeds", "200", *flags[14:]]
    assert more.count("--seeds") == 1 and main(more) == 0
    assert list(json.loads((out / "study.json").read_text())["runs"]) == ["seed-100/rt-ir", "seed-100/ppo", "seed-200/rt-ir"]
    paired = json.loads((out / "paired" / "paired.json").read_text())
    assert set(paired["variants"]["rt-ir"]["per_seed"]) == {"100", "200"} and paired["pairs"][0]["seeds"] == [100]
    assert (out / "seed-200" / "table.md").is_file()


def test_an_out_that_is_no_study_exits_2(tmp_path, capsys):
    file = tmp_path / "file"
    file.write_text("x")
    used = tmp_path / "used"
    used.mkdir()
    (used / "notes.txt").write_text("x")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "study.json").write_text("{")
    for out, says in ((file, "is a file"), (used, "not a study"), (broken, "not a study's record")):
        with pytest.raises(SystemExit) as e:
            main(["table1", "--out", str(out), "--preset", "quick-cpu"])
        assert e.value.code == 2 and says in capsys.readouterr().err

