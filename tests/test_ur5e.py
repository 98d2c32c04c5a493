import newton
import numpy as np
import pytest
import warp as wp

from warp_nutbolt.assets.ur5e import forward_kinematics
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.arm_ik import ArmIK, tool_down_quat

CFG = SimConfig()


@pytest.fixture(scope="module")
def ik():
    return ArmIK(CFG, 3)


def test_newton_model_matches_dh_forward_kinematics(ik):
    # Newton's FK of our authored arm equals the textbook DH product at random joint angles.
    rng = np.random.default_rng(0)
    model = ik.model
    for _ in range(5):
        q = np.zeros(model.joint_coord_count, dtype=np.float32)
        q[:6] = rng.uniform(-np.pi, np.pi, 6)
        state = model.state()
        newton.eval_fk(model, wp.array(q), model.joint_qd, state)
        flange = state.body_q.numpy()[5]
        ref = forward_kinematics(CFG.robot, q[:6].astype(np.float64))
        assert np.allclose(flange[:3], ref[:3, 3], atol=1e-5)
        rot = np.array(wp.quat_to_matrix(wp.quat(*flange[3:]))).reshape(3, 3)
        assert np.allclose(rot, ref[:3, :3], atol=1e-5)


def test_public_dimensions_and_identified_masses(ik):
    # UR5e reach at full stretch: |a2| + |a3| + d5... the DH table itself, and the paper's masses.
    assert CFG.robot.dh_d == (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
    masses = ik.model.body_mass.numpy()
    assert np.allclose(masses[:6], [3.768, 7.958, 2.746, 1.269, 1.200, 0.315], atol=1e-6)
    assert np.isclose(masses[6:9].sum(), 1.399, atol=1e-6)  # housing + two fingers = gripper
    ke = ik.model.joint_target_ke.numpy()[:6]
    assert np.allclose(ke, [24868.0] * 3 + [5652.27] * 3)
    assert np.allclose(ik.model.joint_friction.numpy()[:6], [2.0] * 3 + [0.1] * 3)
    assert np.allclose(ik.model.joint_effort_limit.numpy()[:6], [150, 150, 150, 28, 28, 28])


def test_ik_reaches_tool_down_poses(ik):
    targets = np.array([[0.45, 0.1, 0.03], [0.40, -0.1, 0.10], [0.5, 0.2, 0.05]])
    yaws = [0.0, 1.0, -2.0]
    quats = np.array([tool_down_quat(y) for y in yaws])
    q = ik.solve(targets, quats, np.repeat(np.asarray(CFG.scene.ik_seed)[None], 3, axis=0), iterations=100)
    for i in range(3):
        T = forward_kinematics(CFG.robot, q[i])
        tcp = T[:3, 3] + T[:3, 2] * CFG.gripper.tcp_offset
        assert np.linalg.norm(tcp - targets[i]) < 1e-4
        assert T[2, 2] < -0.9999  # tool axis points down
        assert np.isclose(np.arctan2(T[1, 0], T[0, 0]), yaws[i], atol=1e-3)
