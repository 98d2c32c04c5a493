"""The start-state curriculum: stages start the nut fewer turns from separation, the last stage
is the paper's start, and evaluation always starts from the paper's start."""

import numpy as np
import pytest

from warp_nutbolt.config import ConfigError
from warp_nutbolt.env import env_configs, make_env
from warp_nutbolt.recorder import evaluation_overrides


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
    assert all(np.abs(bank["arm"] - a).max(axis=1).min() < 1e-5 for a in arm)
    assert np.all(obs[:, 20] < 0.5 * env.sim_cfg.nut_bolt.nut_across_flats)
    # ... and the expert's command with it: the finger target inside the nut, so they squeeze
    # from the first step (a target at the measured opening let the nut slip out).
    assert np.all(env.command.numpy()[:, 6] < obs[:, 20] - 1e-3)
    env.set_curriculum_stage(1)
    env.reset()
    left = turns_left(env)
    assert np.all(left <= 0.5 + 1e-3)
    with pytest.raises(ConfigError, match="curriculum.stages"):
        env_configs(curriculum={"stages": [0.0, 1.0]})  # stage 0 needs the expert source
