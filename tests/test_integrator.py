"""`SimConfig.integrator` and `SimConfig.impratio` reach SolverMuJoCo; a drive at its torque limit under either integrator.

The UR5e's torque limits act on the implicit step's force (warp_nutbolt/sim/drive_torque_limit.py), so
a drive at its limit is a constant torque to either integrator's metric: the joint accelerates at
torque / inertia (Newton's second law), not at the speed cap effort / (h K) that the discrete
step map imposed while the limit sat only on the joint (docs/grip.md).
"""

import mujoco
import numpy as np
import pytest

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.simulator import Simulator

WRIST = 5
"""Joint 6: its axis is the tool axis, vertical with the tool pointing down, so gravity does not load it."""


def wrist_inertia(sim: Simulator) -> float:
    """Joint 6's diagonal entry of MuJoCo's joint-space mass matrix at the start pose [kg m^2], armature included."""
    m = sim.solver.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = sim.solver.mjw_data.qpos.numpy()[0]
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dof = int(sim.model.joint_qd_start.numpy()[sim.scene.layout.arm.joints[WRIST]])
    return float(full[dof, dof])


@pytest.mark.parametrize("integrator, mujoco_integrator", [("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST), ("discrete", mujoco.mjtIntegrator.mjINT_DISCRETE)])
def test_a_torque_limited_wrist_accelerates_at_its_limit_over_its_inertia(integrator, mujoco_integrator):
    sim = Simulator(SimConfig(worlds=1, integrator=integrator, graph_capture=False))
    assert int(sim.solver.mjw_model.opt.integrator) == int(mujoco_integrator)
    inertia = wrist_inertia(sim)
    # A target 3 rad away asks 5652 N m/rad x 3 rad, far past the 28 N m limit, for all of one
    # policy step (the wrist covers about 0.34 rad of it).
    coord = int(sim.arm_coords()[0, WRIST])
    targets = sim.control.joint_target_q.numpy()
    targets[coord] += 3.0
    sim.control.joint_target_q.assign(targets)
    sim.step()
    dof = int(sim.model.joint_qd_start.numpy()[sim.scene.layout.arm.joints[WRIST]])
    speed = float(sim.state_0.joint_qd.numpy()[dof])
    robot = sim.cfg.robot
    # The other joints' drives hold them, so the wrist's own diagonal inertia is what it turns
    # (measured within 0.4%).
    assert speed == pytest.approx(robot.effort_limit[WRIST] * sim.cfg.policy_dt / inertia, rel=0.02)
    # The cap the joint-level limit gave "discrete": 28 N m / (1/120 s x 5652 N m/rad) = 0.594 rad/s.
    assert speed > 10.0 * robot.effort_limit[WRIST] / (sim.cfg.physics_dt * robot.joint_stiffness(WRIST))


def test_impratio_reaches_the_solver():
    sim = Simulator(SimConfig(worlds=1, impratio=10.0, graph_capture=False))
    assert sim.solver.mj_model.opt.impratio == pytest.approx(10.0)
    # MuJoCo-Warp keeps 1 / sqrt(impratio), the form its friction rows use.
    assert float(sim.solver.mjw_model.opt.impratio_invsqrt.numpy().ravel()[0]) == pytest.approx(10.0**-0.5, rel=1e-6)
