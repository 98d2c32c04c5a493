"""The stiction weld (`gripper.stiction`, sim/grip_stiction.py) at the paper's 1/120 s step: it
takes a nut that both pads touch, holds it where the pads took it while the wrist turns at
random, and lets go when the fingers' targets open; a nut the closed fingers push round is never taken."""

import numpy as np
import torch
import warp as wp

from warp_nutbolt.sim.grip_stiction import HELD_FRICTION
from warp_nutbolt.tasks.make_env import make_env

STICTION = {"integrator": "discrete", "controller": {"hold_pose": True}, "gripper": {"stiction": True}}


def nut_in_finger_frame(sim) -> np.ndarray:
    """Each world's nut position in the frame of the +y finger [m], shape (worlds, 3)."""
    body_q = sim.state_0.body_q.numpy()
    fingers, nuts = sim.scene.body_index(sim.scene.layout.gripper.fingers[0]), sim.indices.nut_body.numpy()
    out = []
    for f, n in zip(fingers, nuts):
        finger = wp.transform(wp.vec3(*body_q[f, :3]), wp.quat(*body_q[f, 3:7]))
        out.append(np.array(wp.transform_point(wp.transform_inverse(finger), wp.vec3(*body_q[n, :3]))))
    return np.array(out)


def pad_and_nut_friction(sim) -> np.ndarray:
    """Slide friction of each world's pad and nut geoms in MuJoCo-Warp, shape (worlds, geoms)."""
    geoms = sim.stiction.geoms.numpy()
    return np.take_along_axis(sim.solver.mjw_model.geom_friction.numpy()[..., 0], geoms, axis=1)


def held_nut_env(worlds: int, stiction: bool):
    """Started from the expert's states just after separation: the nut gripped at A_g = -0.5."""
    cfg = {**STICTION, "gripper": {"stiction": stiction}}
    return make_env(worlds=worlds, seed=3, auto_reset=False, curriculum={"stages": [0.0], "source": "expert", "expert_episodes": 1}, **cfg)


def shake(env, hold: torch.Tensor, steps: int) -> None:
    """`steps` policy steps of Gaussian noise 1.0 on the rotation actions (grip_hold's test)."""
    g = torch.Generator().manual_seed(0)
    for _ in range(steps):
        a = hold.clone()
        a[:, 3:6] += torch.randn(hold.shape[0], 3, generator=g)
        env.step(a.clamp(-1.0, 1.0))


def test_the_weld_takes_holds_and_lets_go_of_a_gripped_nut():
    """Taken as the fingers close on it; over 25 policy steps of rotation noise 1.0 the nut stays within
    3 mm of where the pads took it (the weld's give at this step), where the pads' friction alone
    lets it slide away steadily, more than 6 mm (docs/grip.md); then the fingers open and the weld
    lets go, the pads' friction coming back."""
    worlds = 2
    hold = torch.zeros(worlds, 7)
    hold[:, 6] = -0.5
    drift = {}
    for stiction in (False, True):
        env = held_nut_env(worlds, stiction)
        sim = env.sim
        env.reset()
        lift = hold.clone()
        lift[:, 2] = 0.3  # grip_hold's: the fingers close on the nut and lift it clear
        for _ in range(10):
            env.step(lift)
        if stiction:
            assert sim.stiction.held.numpy().tolist() == [1, 1]
            assert np.all(sim.solver.mjw_data.eq_active.numpy()[:, sim.stiction.weld])
            assert np.allclose(pad_and_nut_friction(sim), HELD_FRICTION)
        start = nut_in_finger_frame(sim)
        shake(env, hold, 25)
        drift[stiction] = np.linalg.norm(nut_in_finger_frame(sim) - start, axis=1)
    assert np.all(drift[True] < 3e-3), drift
    assert np.all(drift[False] > 6e-3), drift
    assert sim.stiction.held.numpy().tolist() == [1, 1]

    release = hold.clone()
    release[:, 6] = 1.0  # open
    for _ in range(10):
        env.step(release)
    assert sim.stiction.held.numpy().tolist() == [0, 0]
    assert not np.any(sim.solver.mjw_data.eq_active.numpy()[:, sim.stiction.weld])
    pads = sim.stiction.pad_finger.numpy()[sim.solver.mjc_geom_to_newton_shape.numpy()[0][sim.stiction.geoms.numpy()[0]]] >= 0
    assert np.allclose(pad_and_nut_friction(sim)[:, pads], sim.cfg.gripper.pad_friction)


def test_a_nut_pushed_round_by_the_closed_fingers_is_never_taken():
    """The scripted expert pushes the nut round with its closed fingers' outside (both pads touch
    it, their gap far below its width): over its first 300 steps, with the fingers closed in more
    than 250 of them, the nut turns more than a full turn and no step takes it."""
    from warp_nutbolt.experts.unscrew_expert import PushUnscrewExpert

    env = make_env(worlds=1, seed=990000, auto_reset=False, **STICTION)
    expert = PushUnscrewExpert(env)
    obs = env.reset()
    expert.reset()
    sim = env.sim
    start = float(sim.thread.thread_angle.numpy()[0])
    closed = 0
    for _ in range(300):
        obs, *_ = env.step(expert.act(obs))
        closed += float(sim.state_0.joint_q.numpy()[sim.stiction.finger_coords.numpy()[0]].sum()) < sim.stiction.min_gap
        assert sim.stiction.held.numpy().tolist() == [0]
    assert closed > 250  # the fingers closed from early on: pushing, not gripping
    assert float(sim.thread.thread_angle.numpy()[0]) - start > 2.0 * np.pi
