"""PPO end to end: it learns a toy task, it is deterministic, it resumes exactly, PEB reads final_obs."""

import json

import pytest
import torch

from warp_nutbolt.cli.main import main
from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.io.episode_file import read_episode
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.trainer import without_timing
from warp_nutbolt.learners.training import make_trainer

SMALL = PPOConfig(rollout_steps=6, epochs=2, minibatches=2, actor_hidden=(32,), critic_hidden=(32,))


def nut_config(**kw):
    base = dict(task="nut", variant="rt-ir", worlds=2, iterations=2, seed=4, env_overrides={"episode_length": 9}, ppo=SMALL)
    base.update(kw)
    return TrainConfig(**base)


def test_ppo_learns_the_point_mass_task(tmp_path):
    """Doing nothing scores about -52 (mean start-goal distance 1.04 for 50 steps); straight to
    the goal at 0.1-0.14 per step about -5.5. PPO must get past -12 within 60 iterations."""
    cfg = TrainConfig(
        task="point-mass",
        variant="ppo",
        worlds=64,
        iterations=60,
        ppo=PPOConfig(rollout_steps=25, actor_hidden=(64, 64), critic_hidden=(64, 64)),
    )
    records = make_trainer(cfg, tmp_path).run(progress=False)
    finished = [r["episode_return_mean"] for r in records if r["episode_return_mean"] is not None]
    assert finished[0] < -40
    assert max(finished[-3:]) > -12, finished[-5:]
    assert records[-1]["success_rate"] > 0.9


def test_same_seed_same_metrics(tmp_path):
    a = make_trainer(nut_config(), tmp_path / "a").run(progress=False)
    b = make_trainer(nut_config(), tmp_path / "b").run(progress=False)
    assert without_timing(a) == without_timing(b)
    c = make_trainer(nut_config(seed=5), tmp_path / "c").run(progress=False)
    assert without_timing(a) != without_timing(c)


def test_resume_continues_exactly(tmp_path):
    straight = make_trainer(nut_config(iterations=3), tmp_path / "straight").run(progress=False)
    first = make_trainer(nut_config(iterations=2), tmp_path / "split")
    first.run(progress=False)
    cfg = TrainConfig.from_dict(json.loads((tmp_path / "split" / "config.json").read_text()))
    import dataclasses

    resumed = make_trainer(dataclasses.replace(cfg, iterations=3), tmp_path / "split", resume=True)
    assert resumed.iteration == 2
    rest = resumed.run(progress=False)
    assert without_timing(rest) == without_timing(straight[2:])
    lines = (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(ln)["iteration"] for ln in lines] == [1, 2, 3]


def test_snapshots_keep_each_nth_iteration_as_a_run_stopped_there_would(tmp_path, capsys):
    """A snapshot is the checkpoint a run of that many iterations ends with (same seed), so
    evaluating it reads the run at that budget; resuming keeps taking them."""
    import dataclasses

    from warp_nutbolt.io.checkpoint import load_checkpoint

    make_trainer(nut_config(iterations=2), tmp_path / "short").run(progress=False)
    make_trainer(nut_config(iterations=3, snapshot_every=2), tmp_path / "long").run(progress=False)
    cfg = TrainConfig.from_dict(json.loads((tmp_path / "long" / "config.json").read_text()))
    make_trainer(dataclasses.replace(cfg, iterations=4), tmp_path / "long", resume=True).run(progress=False)
    kept = sorted(p.name for p in (tmp_path / "long" / "checkpoints").glob("iteration-*.pt"))
    assert kept == ["iteration-000002.pt", "iteration-000004.pt"]
    snap = load_checkpoint(tmp_path / "long" / "checkpoints" / "iteration-000002.pt")
    short = load_checkpoint(tmp_path / "short" / "checkpoints" / "latest.pt")
    assert snap["iteration"] == 2 and snap["transitions"] == short["transitions"]
    for name, tensor in short["agent"].items():
        assert torch.equal(snap["agent"][name], tensor), name
    assert load_checkpoint(tmp_path / "long" / "checkpoints" / "iteration-000004.pt")["iteration"] == 4
    # Its setting is the run's: --resume keeps it and refuses a new one.
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--resume", str(tmp_path / "long"), "--snapshot-every", "3"])
    assert exit_.value.code == 2 and "--snapshot-every" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="snapshot_every"):
        nut_config(snapshot_every=-1)
    with pytest.raises(ConfigError, match="snapshot_every"):
        nut_config(snapshot_every=2, learner="skrl")


def test_resume_from_a_portable_checkpoint_keeps_the_learner_and_starts_new_episodes(tmp_path):
    """warp_nutbolt/io/portable_checkpoint.py's copy: the learner resumes exactly, the worlds afresh."""
    import dataclasses

    from warp_nutbolt.io.checkpoint import load_checkpoint, portable_resume_state, save_checkpoint
    from warp_nutbolt.kernels.episode import LOG_NAMES
    from warp_nutbolt.tasks.unscrew import GLOBAL_STATE_ARRAYS

    run = tmp_path / "run"
    first = make_trainer(nut_config(iterations=2), run)
    first.run(progress=False)
    latest = run / "checkpoints" / "latest.pt"
    full = load_checkpoint(latest)
    save_checkpoint(latest, portable_resume_state(full, GLOBAL_STATE_ARRAYS), keep_previous=False)
    slim = load_checkpoint(latest)
    assert set(slim["env"]) == set(GLOBAL_STATE_ARRAYS) and "tracker" not in slim
    resumed = make_trainer(dataclasses.replace(nut_config(), iterations=3), run, resume=True)
    assert resumed.iteration == 2 and resumed.transitions == full["transitions"]
    for name, value in resumed.agent.state_dict().items():
        assert torch.equal(value.cpu(), full["agent"][name]), name
    assert int(resumed.env.extras.counters["episodes"]) == int(full["env"]["log"][LOG_NAMES.index("episodes")])  # global counters back
    assert torch.all(resumed.env.extras.episode_step == 0)  # every world at the start of an episode
    assert len(resumed.run(progress=False)) == 1


def test_init_from_starts_a_new_run_from_another_runs_learner(tmp_path, capsys):
    from warp_nutbolt.io.checkpoint import load_checkpoint

    make_trainer(nut_config(iterations=2), tmp_path / "a").run(progress=False)
    source = tmp_path / "a" / "checkpoints" / "latest.pt"
    full = load_checkpoint(source)
    second = make_trainer(nut_config(iterations=1, seed=9, init_from=str(source)), tmp_path / "b")
    assert second.iteration == 0 and second.transitions == 0
    for name, value in second.agent.state_dict().items():
        assert torch.equal(value.cpu(), full["agent"][name]), name
    record = json.loads((tmp_path / "b" / "config.json").read_text())
    assert record["init_from"] == str(source)
    assert record["init_from_source"] == {
        "checkpoint": str(source), "variant": "rt-ir", "iteration": 2, "transitions": full["transitions"], "lineage": full["lineage"],
    }  # fmt: skip
    assert len(second.run(progress=False)) == 1
    # --init-log-std replaces only the exploration's width.
    narrow = make_trainer(nut_config(iterations=1, seed=9, init_from=str(source), init_from_log_std=-4.5), tmp_path / "n")
    assert torch.equal(narrow.agent.actor.log_std.detach().cpu(), torch.full_like(full["agent"]["actor.log_std"], -4.5))
    for name, value in narrow.agent.state_dict().items():
        assert name == "actor.log_std" or torch.equal(value.cpu(), full["agent"][name]), name
    # It resumes from its own checkpoint, like any run.
    import dataclasses

    resumed = make_trainer(dataclasses.replace(TrainConfig.from_dict(record), iterations=2), tmp_path / "b", resume=True)
    assert resumed.iteration == 1 and len(resumed.run(progress=False)) == 1
    # A policy that observes another layout (rt-ir has the remaining-time input, ppo not) is refused.
    args = ["train", "--variant", "ppo", "--worlds", "2", "--iterations", "1", "--episode-length", "9", "--no-progress"]
    with pytest.raises(SystemExit) as info:
        main([*args, "--init-from", str(source), "--out", str(tmp_path / "c")])
    assert info.value.code == 2 and "observes" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["train", "--resume", str(tmp_path / "b"), "--init-from", str(source)])
    assert info.value.code == 2 and "--init-from" in capsys.readouterr().err


def test_peb_bootstraps_from_the_true_final_observation(tmp_path):
    cfg = TrainConfig(task="point-mass", variant="peb", worlds=4, iterations=1, env_overrides={"episode_length": 3}, ppo=SMALL)
    trainer = make_trainer(cfg, tmp_path)
    seen = []
    step = trainer.env.step

    def spy(actions):  # values as the trainer sees them: before the next step moves the normaliser
        out = step(actions)
        seen.append((trainer.agent.value(out[0]), trainer.agent.value(out[4].final_obs)))
        return out

    trainer.env.step = spy
    trainer._rollout()
    st = trainer.storage
    for t in range(st.steps):
        if st.truncated[t].all():
            value_after_reset, value_final = seen[t]
            torch.testing.assert_close(st.final_values[t], value_final)
            assert not torch.allclose(value_final, value_after_reset)
    assert st.truncated.any()


def test_staggered_episodes_end_where_their_drawn_start_says(tmp_path):
    """With stagger_episodes each world's first episode starts s ~ U{0..8} steps into its 9-step
    limit (NumPy's draw from the run's seed and rank): it observes (9 - s) / 9 of its time left
    and is truncated after 9 - s steps."""
    import numpy as np

    from kernels.observations import obs_columns

    trainer = make_trainer(nut_config(worlds=4, stagger_episodes=True), tmp_path)
    s = np.random.default_rng([4, 0]).integers(0, 9, size=4)
    assert len(set(s.tolist())) > 1
    np.testing.assert_array_equal(trainer.env.step_count.numpy(), s)
    column = obs_columns(True)["remaining_time"][0]
    np.testing.assert_allclose(trainer.obs[:, column].numpy(), (9 - s) / 9, rtol=1e-6)
    first_end = np.full(4, -1)
    for k in range(9):
        _, _, _, truncated, _ = trainer.env.step(torch.zeros(4, trainer.env.action_dim))
        first_end[(first_end < 0) & truncated.numpy()] = k + 1
    np.testing.assert_array_equal(first_end, 9 - s)


def test_a_staggered_run_resumed_from_a_portable_checkpoint_is_staggered_again(tmp_path):
    """A portable checkpoint restarts every world; a staggered run then draws each world's start
    again, from NumPy's generator on (seed, rank, iteration), not leaving them in lock-step."""
    import numpy as np

    from warp_nutbolt.io.checkpoint import load_checkpoint, portable_resume_state, save_checkpoint
    from warp_nutbolt.tasks.unscrew import GLOBAL_STATE_ARRAYS

    run = tmp_path / "run"
    make_trainer(nut_config(worlds=4, stagger_episodes=True), run).run(progress=False)
    latest = run / "checkpoints" / "latest.pt"
    save_checkpoint(latest, portable_resume_state(load_checkpoint(latest), GLOBAL_STATE_ARRAYS), keep_previous=False)
    resumed = make_trainer(nut_config(worlds=4, stagger_episodes=True, iterations=3), run, resume=True)
    assert resumed.worlds_restarted and resumed.iteration == 2
    s = np.random.default_rng([4, 0, 2]).integers(0, 9, size=4)
    assert len(set(s.tolist())) > 1
    np.testing.assert_array_equal(resumed.env.step_count.numpy(), s)
    # A full checkpoint keeps the worlds where they were: nothing is drawn again.
    full = make_trainer(nut_config(worlds=4, stagger_episodes=True), tmp_path / "full")
    full.run(progress=False)
    where = full.env.step_count.numpy().copy()
    again = make_trainer(nut_config(worlds=4, stagger_episodes=True, iterations=3), tmp_path / "full", resume=True)
    assert not again.worlds_restarted
    np.testing.assert_array_equal(again.env.step_count.numpy(), where)


def test_train_cli_writes_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "train",
        "--task",
        "point-mass",
        "--variant",
        "rt-i",
        "--worlds",
        "4",
        "--iterations",
        "2",
        "--rollout-steps",
        "5",
        "--no-progress",
    ]
    assert main([*args, "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["iteration"] == 2 and summary["transitions"] == 40
    config = json.loads((out / "config.json").read_text())
    assert config["variant"] == "rt-i" and config["ppo"]["rollout_steps"] == 5
    assert config["ppo"]["cuda_graph"] is True  # the default; it acts only on CUDA
    records = [json.loads(ln) for ln in (out / "metrics.jsonl").read_text().splitlines()]
    required = ("iteration", "transitions", "transitions_per_s", "episode_return_mean", "success_rate", "separation_time_mean",
                "lr", "approx_kl", "clip_frac", "explained_variance", "value_loss", "policy_loss", "entropy", "reward_term_mean/distance")  # fmt: skip
    for key in required:
        assert key in records[-1], key
    assert (out / "checkpoints" / "latest.pt").exists() and any((out / "tb").iterdir())
    assert not list((out / "checkpoints").glob("*.tmp"))
    # Misuse: reusing a run directory, or changing the saved config on resume.
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out)])
    assert exit_info.value.code == 2
    assert "--resume" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--resume", str(out), "--worlds", "8"])
    assert exit_info.value.code == 2 and "only --iterations may change" in capsys.readouterr().err
    assert main(["train", "--resume", str(out), "--iterations", "3", "--no-progress"]) == 0
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 3


def test_train_set_reaches_the_env_and_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--worlds", "2", "--iterations", "1", "--rollout-steps", "2", "--episode-length", "9", "--no-progress",
            "--set", "reward.im_near_nut_only=true", "--set", "reward.tl_bonus=25.5", "--no-cuda-graph", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["ppo"]["cuda_graph"] is False
    assert saved["env_overrides"] == {"episode_length": 9, "reward": {"im_near_nut_only": True, "tl_bonus": 25.5}}
    # The checkpoint rebuilds the same env: its episode file records the reward it ran with.
    episode = tmp_path / "ep.npz"
    assert main(["record", "--checkpoint", str(out / "checkpoints" / "latest.pt"), "--steps", "2", "--out", str(episode)]) == 0
    reward = read_episode(episode).metadata["task_config"]["reward"]
    assert reward["im_near_nut_only"] is True and reward["tl_bonus"] == 25.5 and reward["success_z"] == 0.00075
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--resume", str(out), "--set", "reward.tl_bonus=1"])
    assert exit_info.value.code == 2 and "--set" in capsys.readouterr().err


def test_set_reaches_ppo_fields_and_unknown_ones_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--worlds", "2", "--iterations", "1", "--rollout-steps", "2", "--episode-length", "9", "--no-progress",
            "--set", "ppo.gamma=0.995", "--set", "ppo.value_clip=0", "--set", "ppo.critic_hidden=[16,16]",
            "--set", "ppo.init_action_mean=[0,0,0,0,0,0,-0.5]", "--set", "curriculum.stages=[0.5]", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["ppo"]["gamma"] == 0.995 and saved["ppo"]["value_clip"] == 0 and saved["ppo"]["critic_hidden"] == [16, 16]
    assert saved["ppo"]["init_action_mean"] == [0, 0, 0, 0, 0, 0, -0.5]
    assert saved["env_overrides"]["curriculum"] == {"stages": [0.5]}
    record = json.loads((out / "metrics.jsonl").read_text().splitlines()[-1])
    assert record["curriculum_stage"] == 0 and 0.0 <= record["phase/turns_to_go"] <= 0.5 + 1e-3
    for bad in ("ppo.gama=0.9", "ppo.gamma=1.5", "ppo.init_action_mean=[2]"):
        with pytest.raises(SystemExit) as info:
            main(["train", "--worlds", "2", "--set", bad, "--out", str(tmp_path / "bad")])
        assert info.value.code == 2 and bad.split("=")[0] in capsys.readouterr().err


def test_the_first_policy_acts_around_the_configured_mean():
    """`ppo.init_action_mean` is the untrained actor's mean (its last layer's weights are scaled
    by 0.01, so the mean varies by a few hundredths over inputs); a mean of the wrong length is
    refused naming the field."""
    from warp_nutbolt.config.sim import ConfigError
    from warp_nutbolt.learners.ppo.agent import PPOAgent

    cfg = PPOConfig(actor_hidden=(32,), critic_hidden=(8,), init_action_mean=(0.0, -0.5))
    agent = PPOAgent(cfg, obs_dim=3, action_dim=2, device=torch.device("cpu"))
    obs = torch.randn(64, 3, generator=torch.Generator().manual_seed(0))
    mean = agent.actor.distribution(obs).mean
    assert torch.allclose(mean, torch.tensor([0.0, -0.5]).expand_as(mean), atol=0.05)
    with pytest.raises(ConfigError, match="ppo.init_action_mean has 2 values; the task has 3"):
        PPOAgent(cfg, obs_dim=3, action_dim=3, device=torch.device("cpu"))


def test_value_normalisation_scales_the_targets_and_maps_values_back():
    """After an update the critic's targets are the returns standardised by their running
    moments (NumPy reference) and `value` answers in return units."""
    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.learners.ppo.storage import RolloutStorage

    cfg = PPOConfig(rollout_steps=8, epochs=1, minibatches=1, actor_hidden=(8,), critic_hidden=(8,))
    agent = PPOAgent(cfg, obs_dim=3, action_dim=2, device=torch.device("cpu"))
    st = RolloutStorage(8, 4, 3, 2, torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(4, 3, generator=g)
    for t in range(8):
        a, logp, v = agent.act(obs)
        st.obs[t].copy_(obs)
        st.actions[t], st.log_probs[t], st.values[t] = a, logp, v
        st.rewards[t] = 100.0 + 10.0 * torch.randn(4, generator=g)  # returns near 10^3
    agent.update(st, agent.value(obs), False, torch.Generator().manual_seed(1))
    mean = float(agent.value_norm.mean[0])
    assert 300.0 < mean < 900.0  # the returns' scale, not the rewards'
    # value() in return units: a critic output of z maps to mean + std z.
    std = float(agent.value_norm.var[0].sqrt())
    assert float(agent._denormalise_value(torch.tensor([1.0]))) == pytest.approx(mean + std, rel=1e-5)
    # The stored targets were standardised in place: |mean| small against 1.
    assert abs(float(st.returns.mean())) < 1.0 and float(st.returns.std()) < 3.0


@pytest.mark.parametrize("frozen", [False, True])
def test_a_frozen_observation_normaliser_keeps_the_rollouts_log_probs(frozen):
    """The update re-evaluates the rollout's actions with the normaliser as it then is: unfrozen,
    observations off its running mean move it and so the policy (log-probs differ); frozen
    (ppo.freeze_obs_norm) the update sees the policy that acted, to float precision."""
    from warp_nutbolt.learners.ppo.agent import PPOAgent

    cfg = PPOConfig(actor_hidden=(8,), critic_hidden=(8,), init_log_std=-3.0, freeze_obs_norm=frozen)
    agent = PPOAgent(cfg, obs_dim=3, action_dim=2, device=torch.device("cpu"))
    g = torch.Generator().manual_seed(0)
    agent.norm.update(torch.randn(1000, 3, generator=g))  # as after imitation
    before = {k: v.clone() for k, v in agent.norm.state_dict().items()}
    shifted = [3.0 + torch.randn(16, 3, generator=g) for _ in range(8)]
    acted = [agent.act(obs)[:2] for obs in shifted]
    with torch.no_grad():
        again = [agent.actor.distribution(agent._normalise(obs)).log_prob(a).sum(-1) for obs, (a, _) in zip(shifted, acted)]
    gap = max(float((lp - lp2).abs().max()) for (_, lp), lp2 in zip(acted, again))
    unchanged = all(torch.equal(before[k], v) for k, v in agent.norm.state_dict().items())
    if frozen:
        assert unchanged and gap < 1e-5
    else:
        assert not unchanged and gap > 1e-3  # an untrained 8-unit actor; a fitted one moves far more


def test_dagger_cut_between_rounds_resumes_with_the_rounds_it_had(tmp_path, monkeypatch):
    """`train --dagger` stopped during its second round (Ctrl-C) keeps the first round's state;
    `train --resume` plays round 2 only and ends with the uncut run's imitated actor and records.
    (Rounds of 9 steps instead of the paper's 700, to keep the test short.)"""
    import dataclasses

    from warp_nutbolt.experts import rollout as expert_rollout
    from warp_nutbolt.io.checkpoint import load_checkpoint
    from warp_nutbolt.learners.imitation import dagger as dagger_module
    from warp_nutbolt.learners.training import DAGGER_STATE

    paper_start = expert_rollout.paper_start_task
    monkeypatch.setattr(expert_rollout, "paper_start_task", lambda cfg, auto_reset: dataclasses.replace(paper_start(cfg, auto_reset), episode_length=9))

    flags = ["--task", "nut", "--variant", "rt-ir", "--worlds", "2", "--iterations", "0", "--seed", "4", "--episode-length", "9", "--dagger", "2", "--dagger-worlds", "2", "--no-progress"]
    assert main(["train", *flags, "--out", str(tmp_path / "uncut")]) == 0

    fit, calls = dagger_module.fit_to_expert, []

    def fit_then_stop(*args, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fit(*args, **kw)

    monkeypatch.setattr(dagger_module, "fit_to_expert", fit_then_stop)
    assert main(["train", *flags, "--out", str(tmp_path / "cut")]) != 0
    cut = tmp_path / "cut"
    assert (cut / DAGGER_STATE).is_file() and not (cut / "checkpoints" / "latest.pt").exists()
    assert len(json.loads((cut / "dagger.json").read_text())["rounds"]) == 1
    monkeypatch.setattr(dagger_module, "fit_to_expert", fit)
    assert main(["train", "--resume", str(cut)]) == 0
    assert not (cut / DAGGER_STATE).exists()

    def rounds(run):
        return [{k: v for k, v in r.items() if k != "seconds"} for r in json.loads((run / "dagger.json").read_text())["rounds"]]

    assert rounds(cut) == rounds(tmp_path / "uncut") and len(rounds(cut)) == 2
    a, b = load_checkpoint(cut / "checkpoints" / "latest.pt"), load_checkpoint(tmp_path / "uncut" / "checkpoints" / "latest.pt")
    assert a["transitions"] == b["transitions"] == 2 * 9 * 2
    for name, value in a["agent"].items():
        assert torch.equal(value, b["agent"][name]), name
