"""`controller.hold_pose`: the commanded TCP pose follows the integrated actions exactly.

Two tilts of 0.6 rad about the world's x then y axes, asked for as eight 0.075 rad steps each, are
a rotation about the tool centre point: its position should not move, and its orientation should
end at exp(0.6 y) exp(0.6 x) R0. Without a pose target the first-order IK steps leave the commanded
TCP millimetres away; with one, where the closed form says.
"""

import numpy as np
import pytest
import torch

from warp_nutbolt import make_env
from warp_nutbolt.config.task import ControllerParams, ResetParams

STEPS_PER_TILT = 8
TILT_ACTION = 0.5


def quat_multiply(a, b):
    """Hamilton product of xyzw quaternions (NumPy reference)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]
    )


def quat_about(axis, angle):
    return np.concatenate([np.sin(0.5 * angle) * np.asarray(axis, float), [np.cos(0.5 * angle)]])


def rotate(q, v):
    u, w = np.asarray(q[:3]), q[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def angle_between(a, b):
    return 2.0 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))


def commanded_tcp(env) -> tuple[np.ndarray, np.ndarray]:
    """Position and xyzw orientation of the TCP at world 0's last command (the task's forward kinematics)."""
    housing = env.pose_target.commanded_body_q().numpy()[env.index["housing"][0]].astype(np.float64)
    offset = np.array([0.0, 0.0, env.sim_cfg.gripper.tcp_offset])
    return housing[:3] + rotate(housing[3:], offset), housing[3:]


def tilt_and_settle(hold_pose: bool):
    env = make_env(worlds=1, variant="ppo", reset=ResetParams(0.0, 0.0), episode_length=100, controller=ControllerParams(hold_pose=hold_pose))
    env.reset()
    still = torch.tensor([[0, 0, 0, 0, 0, 0, 0.6]])  # fingers keep their start opening
    for _ in range(6):
        env.step(still)
    start = commanded_tcp(env)
    for axis in (3, 4):
        tilt = still.clone()
        tilt[0, axis] = TILT_ACTION
        for _ in range(STEPS_PER_TILT):
            env.step(tilt)
    for _ in range(3):
        env.step(still)
    angle = STEPS_PER_TILT * TILT_ACTION * env.task_cfg.controller.rotation_scale
    expected_rotation = quat_multiply(quat_about([0, 1, 0], angle), quat_multiply(quat_about([1, 0, 0], angle), start[1]))
    return start, commanded_tcp(env), expected_rotation


@pytest.mark.parametrize("hold_pose", [True, False])
def test_a_rotation_about_the_tcp_leaves_the_commanded_tcp_where_it_was(hold_pose):
    (p0, _), (p1, q1), expected = tilt_and_settle(hold_pose)
    moved = np.linalg.norm(p1 - p0)
    turned_off = angle_between(q1, expected)
    if hold_pose:
        assert moved < 1e-5  # 10 um
        assert turned_off < 1e-3
    else:
        # The increments alone: the second-order misses add up to millimetres (measured 3.0 mm),
        # and the orientation ends visibly off the closed form.
        assert moved > 1e-3
        assert turned_off > 5e-3
