"""`SimConfig.integrator`: SolverMuJoCo's integrator, and why "discrete" is not the default."""

import mujoco
import pytest

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.simulator import Simulator

WRIST = 5
"""Joint 6: its axis is the tool axis, vertical with the tool pointing down, so gravity does not load it."""


def _wrist_speed_at_its_torque_limit(integrator: str) -> tuple[Simulator, float]:
    """Joint 6 driven towards a target 3 rad away for 1 s; its speed at the end [rad/s]."""
    sim = Simulator(SimConfig(worlds=1, integrator=integrator, graph_capture=False))
    coord = int(sim.arm_coords()[0, WRIST])
    targets = sim.control.joint_target_q.numpy()
    targets[coord] += 3.0
    sim.control.joint_target_q.assign(targets)
    for _ in range(20):
        sim.step()
    dof = int(sim.model.joint_qd_start.numpy()[sim.scene.layout.arm.joints[WRIST]])
    return sim, float(sim.state_0.joint_qd.numpy()[dof])


@pytest.mark.parametrize("integrator, mujoco_integrator", [("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST), ("discrete", mujoco.mjtIntegrator.mjINT_DISCRETE)])
def test_the_solver_steps_with_the_configured_integrator(integrator, mujoco_integrator):
    sim, speed = _wrist_speed_at_its_torque_limit(integrator)
    assert int(sim.solver.mjw_model.opt.integrator) == int(mujoco_integrator)
    robot = sim.cfg.robot
    # 28 N m over (1/120 s x 5652 N m/rad): 0.594 rad/s.
    limit = robot.effort_limit[WRIST] / (sim.cfg.physics_dt * robot.joint_stiffness(WRIST))
    if integrator == "discrete":
        # The discrete step map keeps the drive's stiffness in its metric (M + h D + h^2 K) while
        # the drive sits at its torque limit: each step's travel then costs h K per rad/s, and the
        # wrist settles where that equals the limit torque.
        assert speed == pytest.approx(limit, rel=0.03)
    else:
        # implicitfast clamps the drive's whole torque: the wrist runs on far past that speed.
        assert speed > 1.5 * limit
