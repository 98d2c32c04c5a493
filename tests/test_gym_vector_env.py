"""The Gymnasium vector env: registered ids, Gymnasium's own checks that apply to vector envs,
seeding, and same-step autoreset with the final observation, checked against the point mass's
closed-form motion."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_space_limit, data_equivalence
from gymnasium.utils.passive_env_checker import check_space, data_shares_objects

import warp_nutbolt  # noqa: F401  (registers the ids)
from warp_nutbolt.config.task import VARIANTS
from warp_nutbolt.tasks.gymnasium_ids import env_id

MAX_STEP = 0.1  # PointMassEnv's default move per unit action


def numpy_of(x):
    return x.cpu().numpy() if isinstance(x, torch.Tensor) else x


def test_every_variant_and_thread_has_an_id():
    for variant in VARIANTS:
        for name in (env_id("nut", variant), env_id("nut", variant, "sdf"), env_id("point-mass", variant)):
            assert name in gym.registry, name
    assert env_id("nut", "rt-ir") == "WarpNutbolt/Unscrew-rt-ir-v0"


def test_the_nut_task_through_make_vec():
    env = gym.make_vec("WarpNutbolt/Unscrew-rt-ir-v0", num_envs=2, device="cpu", episode_length=5)
    obs, info = env.reset(seed=0)
    assert env.num_envs == 2 and env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    assert obs.shape == (2, env.single_observation_space.shape[0]) and obs.dtype == torch.float32
    assert env.single_action_space.shape == (7,)
    for space, kind in ((env.single_observation_space, "observation"), (env.single_action_space, "action")):
        check_space(space, kind, lambda s: None)  # Gymnasium's space checks (they warn on oddities)
    check_space_limit(env.single_action_space, "action")
    with pytest.warns(UserWarning, match="infinity"):  # observations are unbounded, and it says so
        check_space_limit(env.single_observation_space, "observation")
    for _ in range(5):
        obs, reward, terminated, truncated, infos = env.step(env.action_space.sample())
    assert reward.shape == (2,) and terminated.dtype == torch.bool
    assert truncated.all() and not terminated.any()  # the limit truncates; nothing terminates early
    assert infos["_final_obs"].all() and not torch.equal(infos["final_obs"], obs)


def test_point_mass_seeding_autoreset_and_data_not_reused():
    def make():
        return gym.make_vec("WarpNutbolt/PointMass-ppo-v0", num_envs=3, device="cpu", episode_length=4)

    a, b = make(), make()
    obs_a, _ = a.reset(seed=7)
    obs_b, _ = b.reset(seed=7)
    assert data_equivalence(numpy_of(obs_a), numpy_of(obs_b), exact=True)
    other, _ = b.reset(seed=8)
    assert not data_equivalence(numpy_of(obs_a), numpy_of(other))
    b.reset(seed=7)
    actions = np.array([[1.0, -0.5], [0.2, 0.3], [-1.0, 1.0]], dtype=np.float32)
    previous = obs_a
    for step in range(1, 5):
        out_a, out_b = a.step(actions), b.step(torch.from_numpy(actions))  # NumPy or torch actions
        assert all(data_equivalence(numpy_of(x), numpy_of(y), exact=True) for x, y in zip(out_a[:4], out_b[:4]))
        obs, reward, terminated, truncated, infos = out_a
        assert not data_shares_objects(numpy_of(obs), numpy_of(previous)) and obs.data_ptr() != previous.data_ptr()
        # Closed form: the position moves by MAX_STEP x action, the reward is minus the distance.
        moved = previous[:, :2] + MAX_STEP * torch.from_numpy(actions)
        seen = infos["final_obs"] if step == 4 else obs
        torch.testing.assert_close(seen[:, :2], moved)
        torch.testing.assert_close(reward, -torch.linalg.norm(previous[:, 2:4] - moved, dim=1))
        assert bool(truncated.all()) == (step == 4) and bool(infos["_final_obs"].all()) == (step == 4)
        previous = obs
    assert not data_equivalence(numpy_of(obs[:, :2]), numpy_of(infos["final_obs"][:, :2]))  # a new episode began


def test_bad_task_is_refused():
    from warp_nutbolt.tasks.gymnasium_env import WarpNutboltVectorEnv

    with pytest.raises(ValueError, match="task='screw'"):
        WarpNutboltVectorEnv(num_envs=2, task="screw")
