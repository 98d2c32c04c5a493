"""Every CLI path the README shows, at a small size; misuse exits 2 with a useful message."""

import json
import subprocess
import sys

import pytest

from warp_nutbolt.cli.main import main


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "warp_nutbolt", *args], capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(
    "args, message",
    [
        (["demo", "--worlds", "0"], "must be at least 1"),
        (["demo", "--worlds", "four"], "not an integer"),
        (["bench", "--thread", "sdf"], "use thread='helix'"),
        (["bench", "--thread", "screw"], "invalid choice"),
        (["demo", "--device", "tpu"], "use cpu, cuda or cuda:N"),
        (["bench", "--device", "cuda"], "no CUDA device"),
        (["train", "--set", "reward.bogus=1", "--out", "unused"], "unknown setting(s) reward.bogus"),
        (["bench", "--set", "sdf.bogus=1"], "unknown setting(s) sdf.bogus"),
        (["bench", "--set", 'sdf.thread_mesh="medium"'], "allowed: fine, coarse"),
        (["demo", "--set", "worlds=8"], "demo has its own flag for it; use --worlds"),
        (["bench", "--set", "collide_every=1.5"], "collide_every=1.5: expected"),
        (["train", "--set", "reward.im_near_nut_only", "--out", "unused"], "is not KEY=VALUE"),
        ([], "required"),
    ],
)
def test_misuse_exits_2_and_names_the_fix(args, message):
    run = _cli(*args)
    assert run.returncode == 2
    assert message in run.stderr


def test_demo_command_last_line_is_json(capsys):
    assert main(["demo", "--device", "cpu", "--worlds", "1", "--grasps", "2"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"turns", "rise_mm", "rise_per_turn_mm"} <= result.keys()
    assert result["turns"] > 0.9
    assert abs(result["rise_per_turn_mm"] - 2.0) < 0.04


def test_bench_command_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--device", "cpu", "--worlds", "2", "--steps", "2", "--warmup", "1", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    written = json.loads(out.read_text())
    for key in ("policy_steps_per_s", "physics_steps_per_s", "device_name", "worlds", "thread", "peak_device_memory_bytes"):
        assert key in written
    assert written["worlds"] == 2 and written["thread"] == "helix"
    assert abs(written["physics_steps_per_s"] - 6 * written["policy_steps_per_s"]) < 1e-6 * written["physics_steps_per_s"]
    assert printed["policy_steps_per_s"] == written["policy_steps_per_s"]
    # The task step is timed on the same scene; its cost over physics follows from the two times.
    assert written["env_graph_captured"] and written["env_steps_per_s"] > 0
    expected = written["env_seconds"] / written["seconds"] - 1.0
    assert abs(written["env_cost_over_physics"] - expected) < 1e-9
    # Faults are counted with the torque cut at one turn per second: 0.05 turns per policy step at
    # most, within the 5% a torque cut by one step's worth of inertia may overshoot; the helix
    # model then keeps every nut on its thread.
    assert 0.0 < written["nut_peak_turns_per_policy_step"] <= 1.05 * 0.05
    assert written["pass_through_faults"] == 0


def test_bench_set_changes_the_scene_and_is_recorded(tmp_path, capsys):
    out = tmp_path / "bench.json"
    argv = ["bench", "--device", "cpu", "--worlds", "1", "--steps", "2", "--warmup", "1", "--physics-only", "--out", str(out)]
    assert main(argv + ["--set", "substeps=3", "--set", "collide_every=3"]) == 0
    written = json.loads(out.read_text())
    assert written["substeps"] == 3 and written["settings"] == {"substeps": 3, "collide_every": 3}
    assert abs(written["physics_steps_per_s"] - 3 * written["policy_steps_per_s"]) < 1e-6 * written["physics_steps_per_s"]


def test_eval_refuses_a_checkpoint_of_another_observation_layout(tmp_path, capsys):
    """The 2026-12-12 policies observe 42 values, before the wrist direction was added: exit 2
    with the reason, no traceback and nothing written."""
    from pathlib import Path

    old = Path(__file__).resolve().parents[1] / "tests/data/policy-42-observations.pt"
    with pytest.raises(SystemExit) as info:
        main(["eval", "--checkpoint", str(old), "--trials", "1", "--out", str(tmp_path / "ev")])
    assert info.value.code == 2
    assert "wrist direction" in capsys.readouterr().err
    assert not (tmp_path / "ev" / "eval.json").exists()


def test_learnable_preset_resolves_and_set_edits_a_copy(tmp_path):
    """`--preset learnable-gpu` gives the paper's 1/120 s physics with the stiction weld under
    discrete with the pose target (docs/grip.md), its curriculum and its exploration; a `--set` inside the preset's nested curriculum changes
    this run's config, not the preset itself."""
    from warp_nutbolt.cli.main import build_parser
    from warp_nutbolt.cli.train import _train_config
    from warp_nutbolt.config.train import PRESETS

    argv = ["train", "--preset", "learnable-gpu", "--worlds", "2", "--out", str(tmp_path / "run"), "--set", "curriculum.min_episodes=8"]
    cfg = _train_config(build_parser().parse_args(argv))
    env = cfg.env_overrides
    assert env["physics_dt"] * env["substeps"] == pytest.approx(0.05)  # still 20 Hz
    assert env["physics_dt"] == pytest.approx(1 / 120) and env["integrator"] == "discrete" and env["controller"]["hold_pose"] is True
    assert env["gripper"]["stiction"] is True
    assert env["curriculum"]["min_episodes"] == 8 and cfg.worlds == 2
    assert cfg.ppo.init_action_mean[6] == -0.5
    assert cfg.ppo.entropy_coef == pytest.approx(0.005) and cfg.stagger_episodes is True  # exploration past stage 1
    assert PRESETS["learnable-gpu"]["env_overrides"]["curriculum"]["min_episodes"] == 128


def test_scratch_preset_is_learnable_gpu_with_the_finish_kept(tmp_path):
    """`--preset scratch` is learnable-gpu's scene and curriculum with half of the paper-start
    starts still on the expert's states, each at the expert's own step, and no expert actions in
    its lineage; building it leaves learnable-gpu's own curriculum as it was."""
    from warp_nutbolt.cli.main import build_parser
    from warp_nutbolt.cli.train import _train_config
    from warp_nutbolt.config.train import PRESETS

    cfg = _train_config(build_parser().parse_args(["train", "--preset", "scratch", "--worlds", "2", "--out", str(tmp_path / "run")]))
    curriculum = cfg.env_overrides["curriculum"]
    assert curriculum["final_replay_share"] == pytest.approx(0.5) and curriculum["expert_time"] is True
    assert curriculum["stages"] == [0, 0.25, 1, 3, 6] and curriculum.get("start_stage", 0) == 0
    assert cfg.env_overrides["gripper"]["stiction"] is True and cfg.env_overrides["physics_dt"] == pytest.approx(1 / 120)
    assert cfg.pretrain_expert_episodes == 0 and cfg.dagger_rounds == 0 and cfg.iterations == 2000
    assert "final_replay_share" not in PRESETS["learnable-gpu"]["env_overrides"]["curriculum"]


def test_fit_steps_sets_each_fit_to_the_expert(tmp_path):
    from warp_nutbolt.cli.main import build_parser
    from warp_nutbolt.cli.train import _train_config
    from warp_nutbolt.config.train import TrainConfig

    base = ["train", "--worlds", "2", "--out", str(tmp_path / "run"), "--dagger", "3"]
    assert _train_config(build_parser().parse_args(base)).pretrain_steps == TrainConfig().pretrain_steps == 2000
    assert _train_config(build_parser().parse_args([*base, "--fit-steps", "8000"])).pretrain_steps == 8000
