"""The task environment on CPU: API, observation kernel, controller, episodes, masked reset, faults."""

import math

import numpy as np
import pytest
import torch

from warp_nutbolt import ConfigError, make_env
from warp_nutbolt.config.task import ResetParams
from warp_nutbolt.kernels.observations import BASE_OBS_DIM
from warp_nutbolt.learners.ppo.vec_env import VecEnv

WORLDS = 3
EL = 8


def quat_canonical(q):
    return q if q[3] >= 0 else -q


def rotate(q, v):
    """Rotate v by the xyzw quaternion q (NumPy reference)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.fixture(scope="module")
def env():
    return make_env(device="cpu", worlds=WORLDS, variant="rt-ir", seed=3, episode_length=EL)


def drive(env, steps, action=None):
    a = torch.zeros(env.num_worlds, env.action_dim) if action is None else action
    out = None
    for _ in range(steps):
        out = env.step(a)
    return out


def test_dimensions_per_variant(env):
    assert (env.num_worlds, env.action_dim, env.obs_dim) == (WORLDS, 7, BASE_OBS_DIM + 1)
    ppo = make_env(worlds=1, variant="ppo")
    assert ppo.obs_dim == BASE_OBS_DIM
    assert make_env(worlds=1, variant="rt-i").obs_dim == ppo.obs_dim + 1
    assert make_env(worlds=1, variant="peb").obs_dim == ppo.obs_dim


def test_bad_configuration_names_the_field():
    with pytest.raises(ConfigError, match="variant='slow'.*allowed: ppo, rt-i, rt-r, rt-ir, peb"):
        make_env(worlds=1, variant="slow")
    with pytest.raises(ConfigError, match="unknown override.*episode_lenght.*allowed:.*episode_length"):
        make_env(worlds=1, episode_lenght=10)


def test_observation_matches_the_state(env):
    """Every observation field recomputed in NumPy from the simulator's state."""
    obs = env.reset().numpy()
    obs_after, *_ = drive(env, 2, torch.full((WORLDS, 7), 0.3))
    obs = obs_after.numpy()
    sim = env.sim
    body_q = sim.state_0.body_q.numpy().astype(np.float64)
    joint_q = sim.state_0.joint_q.numpy()
    origin = env.world_origin
    for w in range(WORLDS):
        nut = body_q[sim.indices.nut_body.numpy()[w]]
        hx = body_q[env.index["housing"][w]]
        tcp = hx[:3] + rotate(hx[3:], np.array([0.0, 0.0, sim.cfg.gripper.tcp_offset]))
        expected = np.concatenate(
            [
                nut[:3] - origin[w],
                quat_canonical(nut[3:]),
                sim.cfg.scene.bolt_position,
                [0, 0, 0, 1],
                joint_q[env.index["arm_coords"][w]],
                [joint_q[env.index["finger_coords"][w]].mean()],
                tcp - origin[w],
                quat_canonical(hx[3:]),
                env.sensor.force_matrix.numpy()[2 * w : 2 * w + 2, 0].reshape(-1),
                np.full(7, 0.3),
                [env.wrist_direction.numpy()[w]],  # JT: -1 (turning off) until joint 6 nears its lower limit
                [(EL - 2) / EL],
            ]
        )
        np.testing.assert_allclose(obs[w], expected, atol=2e-6)
        assert obs[w, BASE_OBS_DIM - 1] == -1.0  # two steps from the start pose: still turning off


def test_zero_action_holds_and_tcp_follows_the_action():
    """Differential IK: 4 steps of +x (z) move the TCP 4 x 5 mm along x (z) and nothing else much."""
    env = make_env(worlds=1, variant="ppo", reset=ResetParams(0.0, 0.0), episode_length=100)
    hold = torch.tensor([[0, 0, 0, 0, 0, 0, 0.6]])  # fingers keep their 20 mm start opening
    env.reset()
    drive(env, 6, hold)  # the arm settles into its gravity sag under the PD drives (< 1 mm)
    settled = env.obs_t[0, 21:24].clone()
    drive(env, 10, hold)
    assert torch.linalg.norm(env.obs_t[0, 21:24] - settled) < 1e-4  # and does not creep from there
    for axis in (0, 2):
        a = hold.clone()
        a[0, axis] = 1.0
        before = env.obs_t[0, 21:24].clone()
        drive(env, 4, a)
        drive(env, 4, hold)  # let the drives settle onto the command
        moved = (env.obs_t[0, 21:24] - before).numpy()
        expected = np.zeros(3)
        expected[axis] = 4 * env.task_cfg.controller.position_scale
        np.testing.assert_allclose(moved, expected, atol=1.5e-3)


def test_joint_speed_clip_and_wrist_direction():
    """A z rotation beyond the joint speed limit moves joint 6 by exactly v_max dt per step."""
    from warp_nutbolt.config.task import ControllerParams

    env = make_env(worlds=1, variant="ppo", reset=ResetParams(0.0, 0.0), controller=ControllerParams(rotation_scale=math.pi))
    env.reset()
    a = torch.tensor([[0, 0, 0, 0, 0, 1.0, 0.6]])
    q6 = env.command.numpy()[0, 5]
    env.step(a)
    step = math.radians(180.0) * env.sim_cfg.policy_dt
    assert env.command.numpy()[0, 5] == pytest.approx(q6 - step, abs=1e-5)
    assert env.wrist_direction.numpy()[0] == -1
    # Keep turning the nut off until joint 6 meets its lower limit: the command stops there and
    # J_TH flips to winding back.
    lower = env.sim_cfg.robot.joint_lower[5]
    n = int(math.ceil((q6 - lower) / step)) + 8
    drive(env, n, a)
    assert env.command.numpy()[0, 5] == pytest.approx(lower, abs=1e-6)
    assert env.wrist_direction.numpy()[0] == 1


def test_truncation_final_obs_and_terms():
    """truncated rises exactly at EL; final_obs is the observation the step produced before the reset."""
    env = make_env(device="cpu", worlds=WORLDS, variant="rt-ir", seed=3, episode_length=EL)
    longer = make_env(device="cpu", worlds=WORLDS, variant="rt-ir", seed=3, episode_length=EL + 5)
    assert isinstance(env, VecEnv)  # the learner's contract (learners/ppo/vec_env.py)
    env.reset()
    longer.reset()
    a = torch.tensor([[0.2, -0.1, 0.3, 0.0, 0.1, 0.4, -0.2]]).repeat(WORLDS, 1)
    for k in range(1, EL + 1):
        obs, reward, terminated, truncated, extras = env.step(a)
        ref_obs, *_ = longer.step(a)
        terms = torch.stack(list(extras.reward_terms.values()), dim=1)
        torch.testing.assert_close(terms.sum(dim=1), reward, rtol=1e-6, atol=1e-5)
        assert not terminated.any()
        assert bool(truncated.all()) == (k == EL), f"step {k}"
    final = extras.final_obs
    # Same seed, same actions, same physics: everything but the time input agrees bit for bit.
    assert torch.equal(final[:, :-1], ref_obs[:, :-1])
    assert torch.all(final[:, -1] == 0.0)  # (EL - CT) / EL at the limit
    assert torch.all(obs[:, -1] == 1.0)  # the new episode starts with all its time
    assert not torch.equal(obs[:, :-1], final[:, :-1])
    assert int(extras.counters["episodes"]) >= WORLDS
    assert torch.all(extras.episode_step == 0)


def pair(seed=5):
    kw = dict(device="cpu", worlds=WORLDS, variant="rt-ir", seed=seed, episode_length=200)
    a, b = make_env(**kw), make_env(**kw)
    a.reset()
    b.reset()
    return a, b


def test_masked_reset_and_fault_guard_leave_other_worlds_bit_identical():
    a, b = pair()
    act = torch.tensor([[0.3, 0.2, -0.4, 0.1, 0.0, 0.5, -0.3]]).repeat(WORLDS, 1)
    drive(a, 3, act)
    drive(b, 3, act)
    assert torch.equal(a.obs_t, b.obs_t)
    b.reset(mask=torch.tensor([False, True, False]))
    assert not torch.equal(a.obs_t[1], b.obs_t[1])
    assert b.obs_t[1, -1] == 1.0
    drive(a, 2, act)
    drive(b, 2, act)
    keep = [0, 2]
    assert torch.equal(a.obs_t[keep], b.obs_t[keep])

    # Blow up world 2 of b: its joint speeds turn NaN.
    qd = b.sim.state_0.joint_qd.numpy()
    qd[b.index["arm_dofs"][2]] = np.nan
    b.sim.state_0.joint_qd.assign(qd)
    before = int(b.extras.counters["faults"])
    obs_a, reward_a, *_ = a.step(act)
    obs_b, reward_b, term_b, trunc_b, extras_b = b.step(act)
    assert extras_b.fault.tolist() == [False, False, True]
    assert int(extras_b.counters["faults"]) == before + 1
    assert bool(trunc_b[2]) and not bool(term_b[2]) and reward_b[2] == 0.0
    assert torch.isfinite(obs_b).all() and torch.isfinite(extras_b.final_obs).all()
    # World 0 has seen neither the masked reset of world 1 nor the fault of world 2.
    assert torch.equal(obs_a[0], obs_b[0]) and reward_a[0] == reward_b[0]
    # The faulted world runs on like any other.
    drive(b, 3, act)
    assert torch.isfinite(b.obs_t).all() and not b.extras.fault.any()


def test_reset_is_seeded_and_randomised():
    a, b = pair(seed=11)
    assert torch.equal(a.obs_t, b.obs_t)
    c = make_env(device="cpu", worlds=WORLDS, variant="rt-ir", seed=12)
    c.reset()
    assert not torch.equal(a.obs_t, c.obs_t)
    # Trial w of a batch replays alone: world w of seed s is world 0 of seed s + w, bit for bit,
    # also under contact-rich random actions (worlds share one origin: no float32 offsets).
    single = make_env(device="cpu", worlds=1, variant="rt-ir", seed=13, episode_length=200)
    assert torch.equal(single.reset()[0], a.obs_t[2])
    nut_z = a.obs_t[:, 2].numpy()
    assert len(set(nut_z.round(6))) == WORLDS  # each world starts elsewhere on the thread
    # The nut stays on the thread: its height and yaw move together, one pitch per turn.
    spec = a.sim_cfg.nut_bolt
    turns = (nut_z - a.sim_cfg.scene.bolt_position[2] - spec.start_nut_height) / spec.pitch
    assert np.all(np.abs(turns) <= a.task_cfg.reset.nut_turn_noise + 1e-4)
    assert np.allclose(a.sim.thread_turns(), turns, atol=1e-4)
    # ... and goes on bit for bit under contact-rich random actions.
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        act = torch.rand(WORLDS, 7, generator=g) * 2 - 1
        obs_batch, *_ = a.step(act)
        obs_single, *_ = single.step(act[2:3])
        assert torch.equal(obs_batch[2], obs_single[0])


def test_actions_are_checked(env):
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(3, 7\)"):
        env.step(torch.zeros(2, 7))
    obs, *_ = env.step(torch.full((WORLDS, 7), float("nan")))
    assert torch.isfinite(obs).all()
    assert int(env.extras.counters["nonfinite_actions"]) >= WORLDS * 7


def test_grasp_contact_forces_balance_the_finger_drives():
    """Close the fingers on the nut and wait: each pad's contact force from the nut (Newton's
    sensor, in the observation) balances its PD drive, ke (q - 0), and the two are opposite."""
    env = make_env(worlds=1, variant="ppo", reset=ResetParams(0.0, 0.0), episode_length=200)
    env.reset()
    down = torch.tensor([[0, 0, -1.0, 0, 0, 0, 0.6]])
    drive(env, 12, down)  # 12 x 5 mm: the TCP from 60 mm above the nut centre to it
    drive(env, 6, torch.tensor([[0, 0, 0, 0, 0, 0, 0.6]]))
    drive(env, 10, torch.tensor([[0, 0, 0, 0, 0, 0, -1.0]]))  # finger target 0: squeeze
    obs = env.obs_t[0].numpy()
    f_pos, f_neg = obs[28:31], obs[31:34]
    q = env.sim.state_0.joint_q.numpy()[env.index["finger_coords"][0]]
    ke = env.sim_cfg.gripper.finger_stiffness
    half_flats = 0.5 * env.sim_cfg.nut_bolt.nut_across_flats
    assert np.all(np.abs(q - half_flats) < 1e-3)  # the pads rest on the flats
    np.testing.assert_allclose(np.linalg.norm(f_pos), ke * q[0], rtol=0.03)
    np.testing.assert_allclose(np.linalg.norm(f_neg), ke * q[1], rtol=0.03)
    np.testing.assert_allclose(f_pos, -f_neg, atol=0.02 * np.linalg.norm(f_pos))


def test_episode_length_drawn_per_episode():
    """Beyond the paper: each episode's time limit drawn from a range; truncation and the
    remaining-time input follow each world's own limit."""
    env = make_env(worlds=4, variant="rt-ir", seed=2, episode_length_range=(3, 7))
    env.reset()
    limits = env.extras.episode_length.clone()
    assert torch.all((limits >= 3) & (limits <= 7)) and len(set(limits.tolist())) > 1
    ended_at = torch.zeros(4, dtype=torch.long)
    for k in range(1, 8):
        obs, _, _, truncated, _ = env.step(torch.zeros(4, 7))
        final = env.extras.final_obs
        for w in range(4):
            if k < limits[w]:
                assert obs[w, -1] == pytest.approx(float(limits[w] - k) / float(limits[w]))
            if bool(truncated[w]) and ended_at[w] == 0:
                ended_at[w] = k
                assert final[w, -1] == 0.0
    assert torch.equal(ended_at, limits)
    with pytest.raises(ConfigError, match="episode_length_range"):
        make_env(worlds=1, episode_length_range=(5, 2))
