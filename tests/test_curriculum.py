"""The start-state curriculum: stages start the nut fewer turns from separation, the last stage
is the paper's start, and evaluation always starts from the paper's start."""

import numpy as np
import pytest

from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.evaluation.recorder import evaluation_overrides
from warp_nutbolt.tasks.make_env import env_configs, make_env


def turns_left(env) -> np.ndarray:
    """Turns from the nut's height to the separation point (one pitch per turn)."""
    nb = env.sim_cfg.nut_bolt
    obs = env.obs_t.numpy()
    return (nb.separation_height - (obs[:, 2] - obs[:, 9])) / nb.pitch


def test_stages_then_the_paper_start():
    env = make_env(worlds=6, seed=2, auto_reset=False, curriculum={"stages": [0.5, 2.0]})
    assert env.curriculum_stages == 3
    env.reset()
    left = turns_left(env)
    assert np.all((left >= 0.05 - 1e-3) & (left <= 0.5 + 1e-3)), left
    env.set_curriculum_stage(1)
    env.reset()
    assert np.all(turns_left(env) <= 2.0 + 1e-3) and turns_left(env).max() > 0.5
    env.set_curriculum_stage(2)  # the paper's start: 9.5 turns, +-0.25 of noise
    env.reset()
    assert np.all(np.abs(turns_left(env) - 9.5) <= 0.25 + 1e-3)
    with pytest.raises(ValueError, match="out of range"):
        env.set_curriculum_stage(3)


def test_start_stage_sets_where_the_first_episodes_start():
    env = make_env(worlds=6, seed=2, auto_reset=False, curriculum={"stages": [0.5, 2.0], "start_stage": 1})
    assert env.curriculum_stage == 1
    env.reset()
    assert np.all(turns_left(env) <= 2.0 + 1e-3) and turns_left(env).max() > 0.5
    # From the expert's bank (built by the expert in an env of its own, without the curriculum).
    env = make_env(worlds=4, seed=1, auto_reset=False, curriculum={"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "start_stage": 1})
    env.reset()
    assert env.curriculum_stage == 1 and np.all(turns_left(env) <= 0.5 + 1e-3)
    for bad in (3, -1, 1.0):
        with pytest.raises(ConfigError, match="curriculum.start_stage"):
            env_configs(curriculum={"stages": [0.5, 2.0], "start_stage": bad})
    # The env itself does not play the expert: built directly, it asks for the bank.
    from warp_nutbolt.tasks.unscrew import UnscrewEnv

    with pytest.raises(ConfigError, match="start bank"):
        UnscrewEnv(*env_configs(worlds=1, curriculum={"stages": [0.0], "source": "expert", "expert_episodes": 1}))


def test_bad_stages_are_refused_and_evaluation_drops_the_curriculum():
    with pytest.raises(ConfigError, match="curriculum.stages"):
        env_configs(curriculum={"stages": [2.0, 1.0]})
    overrides = evaluation_overrides({"curriculum": {"stages": [0.5]}, "episode_length": 100}, None)
    assert "curriculum" not in overrides and overrides["episode_length"] == 100


def test_expert_source_starts_from_the_experts_states():
    """Stage 0 of the 'expert' source: the expert's own states between separation and success
    (the nut off the thread, held in the closed fingers on its way to C); stage 1 adds states
    up to 0.5 turns below separation, on the thread."""
    env = make_env(worlds=4, seed=1, auto_reset=False, curriculum={"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1})
    bank = env.start_bank
    assert np.all(np.diff(bank["turns_left"]) >= 0) and bank["turns_left"][0] < 0 < bank["turns_left"][-1]
    env.reset()
    obs = env.obs_t.numpy()
    assert np.all(turns_left(env) <= 1e-3)
    assert np.all(env.sim.thread.engaged.numpy() == 0)  # off the thread, as the expert held it
    # The arm starts exactly in one of the bank's poses, the fingers closed on the nut.
    arm = obs[:, 14:20]
    drawn = [int(np.abs(bank["arm"] - a).max(axis=1).argmin()) for a in arm]
    assert all(np.abs(bank["arm"][k] - a).max() < 1e-5 for k, a in zip(drawn, arm))
    half_flats = 0.5 * env.sim_cfg.nut_bolt.nut_across_flats
    assert np.all(obs[:, 20] < half_flats)
    # ... and that state's command with it: the finger target inside the nut, so they squeeze
    # from the first step (a target at the measured opening let the nut slip out).
    np.testing.assert_allclose(env.command.numpy(), bank["command"][drawn], atol=1e-6)
    assert np.all(env.command.numpy()[:, 6] < half_flats - 1e-3)
    # The nut starts where the expert held it in the pads (its pose from the bolt's base), not
    # upright on the axis at the angle where the thread let it go.
    nut = env.sim.state_0.body_q.numpy()[env.sim.indices.nut_body.numpy()]
    from_bolt = nut[:, :3] - env.sim.indices.bolt_position.numpy()
    for position, quat in zip(from_bolt, nut[:, 3:]):
        same_position = np.abs(bank["nut_pose"][:, :3] - position).max(axis=1) < 1e-5
        same_rotation = np.abs(np.abs(bank["nut_pose"][:, 3:] @ quat) - 1.0) < 1e-5
        assert np.any(same_position & same_rotation)
    env.set_curriculum_stage(1)
    env.reset()
    left = turns_left(env)
    assert np.all(left <= 0.5 + 1e-3)
    with pytest.raises(ConfigError, match="curriculum.stages"):
        env_configs(curriculum={"stages": [0.0, 1.0]})  # stage 0 needs the expert source


def test_new_band_share_draws_the_stages_new_states():
    """With `new_band_share=1` every start past stage 0 comes from the stage's new band: more
    turns to go than the stage before allowed (here more than 0, so all on the thread), where
    without it the bank's free-nut states come up too. Stage 0 has no band and draws as before."""
    cu = {"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "new_band_share": 1.0}
    env = make_env(worlds=8, seed=3, auto_reset=False, curriculum=cu)
    left_in_bank = env.start_bank["turns_left"]
    band = (left_in_bank > 0) & (left_in_bank <= 0.5)
    assert 0 < band.sum() < (left_in_bank <= 0.5).sum()  # the stage has old states to skip
    env.reset()
    assert np.all(env.sim.thread.engaged.numpy() == 0)
    env.set_curriculum_stage(1)
    env.reset()
    left = turns_left(env)
    assert np.all(env.sim.thread.engaged.numpy() == 1) and np.all((left > 0) & (left <= 0.5 + 1e-3)), left
    with pytest.raises(ConfigError, match="new_band_share"):
        env_configs(curriculum=cu | {"new_band_share": 1.5})
    with pytest.raises(ConfigError, match="new_band_share needs"):
        env_configs(curriculum={"stages": [0.5], "new_band_share": 0.5})


def test_evaluation_can_start_from_the_experts_states(tmp_path, capsys):
    """`eval --start-turns X` starts every trial from an expert state at most X turns from
    separation (a diagnostic), says so in eval.json, and puts no paper column beside it; without
    it trials start at the paper's 9.5 turns."""
    from warp_nutbolt.evaluation.recorder import record_expert
    from warp_nutbolt.evaluation.report import markdown_table
    from warp_nutbolt.evaluation.trials import table_one
    from warp_nutbolt.io.episode_file import read_episode

    one_expert = {"curriculum": {"expert_episodes": 1}}  # the bank from one expert episode keeps the test short
    near = table_one(read_episode(record_expert(tmp_path / "near.npz", trials=4, seed=7, steps=2, start_turns=1.0, **one_expert)))
    paper = table_one(read_episode(record_expert(tmp_path / "paper.npz", trials=2, seed=7, steps=2, **one_expert)))
    near_turns = [t["turns_to_go_first_step"] for t in near["per_trial"]]
    assert all(t <= 1.0 + 0.01 for t in near_turns), near_turns
    assert all(abs(t["turns_to_go_first_step"] - 9.5) <= 0.25 + 0.01 for t in paper["per_trial"])
    # The paper's start is on the thread with the gripper open; the breakdown counts every trial once.
    assert not any(t["grasped_first_step"] for t in paper["per_trial"])
    from warp_nutbolt.evaluation.report import START_STATES, outcomes_by_start_state

    kinds = outcomes_by_start_state(near["per_trial"])
    assert sum(v["trials"] for v in kinds.values()) == 4
    assert outcomes_by_start_state(paper["per_trial"])[START_STATES[2]]["trials"] == 2
    near["variant"] = paper["variant"] = "rt-ir"
    near["start"], paper["start"] = {"expert_states_max_turns_to_go": 1.0}, "paper"
    text = markdown_table([near, paper], ["near", "paper-start"])
    assert "from expert states <= 1 turns to go" in text
    assert text.splitlines()[0].count("paper rt-ir") == 1 and text.index("paper rt-ir") > text.index("paper-start")
    from warp_nutbolt.cli.main import main

    with pytest.raises(SystemExit) as info:
        main(["eval", "--expert", "--start-turns", "-1", "--out", str(tmp_path / "bad")])
    assert info.value.code == 2 and "at least 0" in capsys.readouterr().err


def test_the_curriculum_judges_only_episodes_that_started_at_its_stage():
    """The episodes that end for an episode length after an advance started at the stage before:
    they must not move the curriculum on again (the GPU run of 2026-12-17 reached stage 3 on
    episodes that had started at stage 1)."""
    import torch

    env = make_env(worlds=2, seed=4, episode_length=3, curriculum={"stages": [0.5, 2.0], "min_episodes": 1, "advance_success": 0.0})
    env.reset()
    still = torch.zeros(2, env.action_dim)

    def episode_then_judge(**kw) -> tuple:
        for _ in range(3):
            env.step(still)
        r = env.end_iteration(2, 0.0, **kw)
        # The 'nut' source starts the arm in its start pose, the gripper open: never holding the nut.
        assert r["curriculum_start/not_held/episodes"] == r["curriculum_episodes"]
        assert r["curriculum_start/held/episodes"] == r["curriculum_start/off_thread/episodes"] == 0
        return r["curriculum_stage"], r["curriculum_episodes"], r["curriculum_success_rate"]

    assert episode_then_judge() == (1, 2, 0.0)
    # These two episodes began (at the resets of the step before the advance) at stage 0.
    assert episode_then_judge() == (1, 0, None)
    # Two ranks' counts, added: each rank's two episodes count twice.
    assert episode_then_judge(sum_over_ranks=lambda t: 2 * t) == (2, 4, 0.0)


def test_stage_counts_latch_success_and_skip_other_stages():
    """count_stage_episodes_kernel against a hand count. After the first step world 0's nut is
    off the thread (the thread model's flag), world 1 grips it on the thread, world 2 does not grip it; world 0 succeeds
    at step 1 and all end at step 2, world 2 having started at another stage."""
    import warp as wp

    from warp_nutbolt.kernels.curriculum_count import STAGE_LOG_SIZE, count_stage_episodes_kernel
    from warp_nutbolt.kernels.episode import METRIC_NAMES

    col = {name: METRIC_NAMES.index(name) for name in ("success", "grasped")}
    cpu = dict(device="cpu")
    stage = wp.array([0.5], dtype=float, **cpu)
    tags = wp.array([0.5, 0.5, 2.0], dtype=float, **cpu)
    kinds = wp.full(3, -1, dtype=wp.int32, **cpu)
    succeeded = wp.zeros(3, dtype=wp.int32, **cpu)
    log = wp.zeros(STAGE_LOG_SIZE, dtype=wp.int32, **cpu)
    for step, done, success in ((1, [0, 0, 0], [1, 0, 0]), (2, [1, 1, 1], [0, 0, 1])):
        metrics = np.zeros((3, len(METRIC_NAMES)), np.float32)
        metrics[:, col["success"]] = success
        engaged = wp.array([0, 1, 1] if step == 1 else [1, 0, 0], dtype=wp.int32, **cpu)  # read at the first step only
        metrics[:, col["grasped"]] = [1.0, 1.0, 0.0] if step == 1 else [1.0, 0.0, 1.0]
        wp.launch(
            count_stage_episodes_kernel, dim=3, device="cpu",
            inputs=[wp.array(done, dtype=wp.int32, **cpu), wp.array(metrics, dtype=float, **cpu), engaged, stage, tags],
            outputs=[kinds, succeeded, log],
        )  # fmt: skip
    assert kinds.numpy().tolist() == [0, 1, 2]  # START_KINDS: off_thread, held, not_held
    assert log.numpy().tolist() == [1, 1, 1, 0, 0, 0, 0, 0]  # per kind: episodes, successes (none started at the paper's start)
    assert succeeded.numpy().tolist() == [1, 0, 1]


def test_on_thread_judging_leaves_out_the_free_nut_starts():
    """With curriculum.judge='on_thread' a stage past 0 is judged by the episodes that started
    with the nut on the thread: its free-nut starts (the expert carrying the nut to C) are
    counted in the log but do not judge it."""
    import torch

    with pytest.raises(ConfigError, match="curriculum.judge"):
        env_configs(curriculum={"judge": "some"})
    cu = {"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "judge": "on_thread", "min_episodes": 1, "advance_success": 0.0}
    env = make_env(worlds=6, seed=3, episode_length=2, curriculum=cu)
    env.set_curriculum_stage(1)
    env.reset()
    for _ in range(2):
        env.step(torch.zeros(6, env.action_dim))
    r = env.end_iteration(6, 0.0)
    kinds = {k: r[f"curriculum_start/{k}/episodes"] for k in ("off_thread", "held", "not_held")}
    assert sum(kinds.values()) == 6 and kinds["off_thread"] > 0 and kinds["held"] + kinds["not_held"] > 0, kinds
    assert r["curriculum_episodes"] == kinds["held"] + kinds["not_held"]


def test_final_replay_share_mixes_the_experts_states_into_the_paper_start():
    """At the paper's start (the last stage) `final_replay_share` of the starts come from the
    expert's states: each such world starts exactly in a bank pose, every other one in the
    paper's start pose (its joints within the arm noise of the start command), tagged
    'paper_start' by the reset and counted so in the stage log. Without it every start is the
    paper's."""
    import torch

    from warp_nutbolt.kernels.curriculum_count import START_KINDS

    worlds = 16
    cu = {"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "start_stage": 2}
    for share in (0.0, 0.5):
        env = make_env(worlds=worlds, seed=5, episode_length=2, curriculum=cu | {"final_replay_share": share})
        env.reset()
        arm = env.obs_t.numpy()[:, 14:20]
        from_bank = np.array([np.abs(env.start_bank["arm"] - a).max(axis=1).min() < 1e-5 for a in arm])
        paper = env.start_kind.numpy() == START_KINDS.index("paper_start")
        np.testing.assert_array_equal(paper, ~from_bank)
        noise = env.task_cfg.reset.arm_joint_noise
        start = env.start_command_wp.numpy()[:, :6]
        assert np.all(np.abs(arm[paper] - start[paper]) <= noise + 1e-5)
        if share == 0.0:
            assert paper.all()
        else:
            assert 0 < from_bank.sum() < worlds, from_bank  # 2 in 65,536 for a fair coin
        for _ in range(2):
            env.step(torch.zeros(worlds, env.action_dim))
        record = env.end_iteration(worlds, 0.0)
        assert record["curriculum_start/paper_start/episodes"] == int(paper.sum())
    with pytest.raises(ConfigError, match="final_replay_share"):
        env_configs(curriculum={"stages": [0.5], "final_replay_share": 0.5})  # source 'nut': no bank to replay


def test_expert_time_starts_an_episode_at_the_experts_step():
    """With `expert_time` a start drawn from the expert's states begins at the expert's own step
    there: the step counter is the bank's step of the pose drawn, and the remaining time observed
    is (length - step) / length. Without it every episode begins at step 0, all its time left."""
    from warp_nutbolt.kernels.observations import obs_columns

    cu = {"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "start_stage": 1}
    for expert_time in (False, True):
        env = make_env(worlds=6, seed=2, auto_reset=False, variant="rt-ir", curriculum=cu | {"expert_time": expert_time})
        bank = env.start_bank
        assert bank["step"].dtype == np.int32 and bank["step"].min() >= 1
        env.reset()
        obs = env.obs_t.numpy()
        drawn = [int(np.abs(bank["arm"] - a).max(axis=1).argmin()) for a in obs[:, 14:20]]
        step = env.step_count.numpy()
        length = env.episode_len.numpy()
        expected = np.minimum(bank["step"][drawn], length - 1) if expert_time else np.zeros(6, np.int32)
        np.testing.assert_array_equal(step, expected)
        if expert_time:
            assert np.all(step > 0)
        time = obs[:, slice(*obs_columns(True)["remaining_time"])][:, 0]
        np.testing.assert_allclose(time, (length - expected) / length, atol=1e-6)
    with pytest.raises(ConfigError, match="expert_time"):
        env_configs(curriculum={"stages": [0.5], "expert_time": True})


def test_episodes_started_at_the_experts_step_judge_the_stage():
    """An episode that starts at the expert's step never sees step 1; it must still be counted by
    the kind of its start. Episodes two steps long, each start at step min(bank step, 1) = 1: one
    step ends all six, and all six are in the stage log, as they are without expert_time (the
    from-scratch preset once stayed at stage 0 for 577 iterations with none counted)."""
    import torch

    from warp_nutbolt.kernels.curriculum_count import BANK_START_KINDS

    cu = {"stages": [0.0, 0.5], "source": "expert", "expert_episodes": 1, "min_episodes": 6, "advance_success": 0.0}
    for expert_time in (False, True):
        env = make_env(worlds=6, seed=2, episode_length=2, variant="rt-ir", curriculum=cu | {"expert_time": expert_time})
        env.reset()
        assert env.step_count.numpy().tolist() == [1 if expert_time else 0] * 6
        steps = 1 if expert_time else 2
        for _ in range(steps):
            env.step(torch.zeros(6, env.action_dim))
        record = env.end_iteration(6 * steps, 0.0)
        assert sum(record[f"curriculum_start/{kind}/episodes"] for kind in BANK_START_KINDS) == 6, (expert_time, record)
        assert record["curriculum_episodes"] == 6 and record["curriculum_stage"] == 1


def test_a_checkpoints_three_kind_stage_log_is_widened_on_resume():
    """Checkpoints from before the paper's-start kind hold a stage log of three kinds; loading one
    pads it with the new kind's zeros and leaves the other arrays as they were."""
    import torch

    from warp_nutbolt.config.task import CurriculumParams
    from warp_nutbolt.kernels.curriculum_count import STAGE_LOG_SIZE
    from warp_nutbolt.tasks.start_curriculum import StartCurriculum

    curriculum = StartCurriculum(CurriculumParams(stages=(0.5,)), None)
    old = {"stage_log": torch.tensor([3, 1, 4, 1, 5, 9], dtype=torch.int32), "step_count": torch.tensor([7])}
    widened = curriculum.widen_saved_log(old)
    assert widened["stage_log"].tolist() == [3, 1, 4, 1, 5, 9] + [0] * (STAGE_LOG_SIZE - 6)
    assert widened["step_count"] is old["step_count"]
    assert curriculum.widen_saved_log(widened)["stage_log"] is widened["stage_log"]
