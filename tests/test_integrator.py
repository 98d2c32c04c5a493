"""`SimConfig.integrator` and `SimConfig.impratio` reach SolverMuJoCo (a drive at its torque
limit under either integrator: tests/test_drive_torque_limit.py)."""

import mujoco
import pytest

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.simulator import Simulator


@pytest.mark.parametrize("integrator, mujoco_integrator", [("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST), ("discrete", mujoco.mjtIntegrator.mjINT_DISCRETE)])
def test_the_solver_steps_with_the_configured_integrator(integrator, mujoco_integrator):
    sim = Simulator(SimConfig(worlds=1, integrator=integrator, graph_capture=False))
    assert int(sim.solver.mjw_model.opt.integrator) == int(mujoco_integrator)


def test_impratio_reaches_the_solver():
    sim = Simulator(SimConfig(worlds=1, impratio=10.0, graph_capture=False))
    assert sim.solver.mj_model.opt.impratio == pytest.approx(10.0)
    # MuJoCo-Warp keeps 1 / sqrt(impratio), the form its friction rows use.
    assert float(sim.solver.mjw_model.opt.impratio_invsqrt.numpy().ravel()[0]) == pytest.approx(10.0**-0.5, rel=1e-6)
