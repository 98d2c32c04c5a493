"""The arm's torque limits on the implicit step's force (warp_nutbolt/sim/drive_torque_limit.py).

Checked against a NumPy reference built from C MuJoCo's mass matrix, by Newton's second law for a
drive at its limit (effort / inertia, where the joint clamp capped "discrete" at effort / (h K)),
and by the behaviour the
limit exists for: at the paper's 1/120 s step a wrist asked to move 0.05 rad settles on its
target, where MuJoCo's own clamp on the start force held it, under "discrete", in a two-step
cycle between +-28 N m 0.012 rad short of it.
"""

import mujoco
import numpy as np
import pytest

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.simulator import Simulator

WRIST = 5
"""Joint 6, about the tool axis: gravity does not load it with the tool pointing down."""


def arm_mass_diagonal(sim: Simulator, world: int) -> np.ndarray:
    """The arm joints' diagonal entries of C MuJoCo's joint-space mass matrix at `world`'s state."""
    m = sim.solver.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = sim.solver.mjw_data.qpos.numpy()[world]
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    newton_dofs = sim.solver.mjc_dof_to_newton_dof.numpy()[0]
    mjc = [int(np.flatnonzero(newton_dofs == dof)[0]) for dof in sim.arm_dofs()[0]]
    return np.array([full[i, i] for i in mjc])


@pytest.mark.parametrize("integrator", ["implicitfast", "discrete"])
def test_limited_targets_match_a_numpy_reference(integrator):
    sim = Simulator(SimConfig(worlds=2, integrator=integrator, graph_capture=False))
    sim.step()  # a forward pass fills MuJoCo's mass matrix
    rng = np.random.default_rng(3)
    q = sim.state_0.joint_q.numpy()
    qd = sim.state_0.joint_qd.numpy()
    coords = sim.arm_coords()
    dofs = sim.arm_dofs()
    qd[dofs] = rng.uniform(-0.05, 0.05, size=dofs.shape)
    sim.state_0.joint_qd.assign(qd)
    # Half the joints asked for a little (unlimited), half for far more than their torque.
    targets = sim.control.joint_target_q.numpy()
    ask = rng.uniform(-0.002, 0.002, size=coords.shape)
    ask[:, ::2] = rng.choice([-1.0, 1.0], size=ask[:, ::2].shape)
    targets[coords] = q[coords] + ask
    sim.control.joint_target_q.assign(targets)

    sim.drive_limit.limit(sim.control, sim.state_0)
    got = sim.drive_limit.control.joint_target_q.numpy()[coords]

    robot, h = sim.cfg.robot, sim.cfg.physics_dt
    k = np.array([robot.joint_stiffness(j) for j in range(6)])
    d = np.array([robot.joint_damping(j) for j in range(6)])
    on_k = 1.0 if integrator == "discrete" else 0.0
    for w in range(2):
        inertia = arm_mass_diagonal(sim, w)
        v = qd[dofs[w]]
        speed_gain = d + on_k * h * k
        start = k * (targets[coords[w]] - q[coords[w]]) - speed_gain * v
        limit = np.array(robot.effort_limit) * (inertia + h * d + on_k * h * h * k) / inertia
        want = q[coords[w]] + (np.clip(start, -limit, limit) + speed_gain * v) / k
        assert got[w] == pytest.approx(want, abs=2e-6)
        assert (np.abs(start) > limit)[::2].all() and (np.abs(start) < limit)[1::2].all()
    # The target the task commanded is left as it was.
    assert sim.control.joint_target_q.numpy()[coords] == pytest.approx(targets[coords])


@pytest.mark.parametrize("integrator", ["implicitfast", "discrete"])
def test_a_torque_limited_wrist_accelerates_at_its_limit_over_its_inertia(integrator):
    sim = Simulator(SimConfig(worlds=1, integrator=integrator, graph_capture=False))
    inertia = arm_mass_diagonal(sim, 0)[WRIST]
    # A target 3 rad away asks 5652 N m/rad x 3 rad, far past the 28 N m limit, for all of one
    # policy step (the wrist covers about 0.34 rad of it).
    coord = int(sim.arm_coords()[0, WRIST])
    targets = sim.control.joint_target_q.numpy()
    targets[coord] += 3.0
    sim.control.joint_target_q.assign(targets)
    sim.step()
    speed = float(sim.state_0.joint_qd.numpy()[sim.arm_dofs()[0, WRIST]])
    robot = sim.cfg.robot
    # The other joints' drives hold them, so the wrist's own diagonal inertia is what it turns
    # (measured within 0.4%): Newton's second law, under either integrator's metric.
    assert speed == pytest.approx(robot.effort_limit[WRIST] * sim.cfg.policy_dt / inertia, rel=0.02)
    # The cap the joint-level limit gave "discrete": 28 N m / (1/120 s x 5652 N m/rad) = 0.594 rad/s.
    assert speed > 10.0 * robot.effort_limit[WRIST] / (sim.cfg.physics_dt * robot.joint_stiffness(WRIST))


@pytest.mark.parametrize("integrator", ["implicitfast", "discrete"])
def test_a_wrist_asked_past_its_limit_settles_on_its_target_at_the_paper_step(integrator):
    sim = Simulator(SimConfig(worlds=1, integrator=integrator, graph_capture=False))
    assert sim.cfg.physics_dt == pytest.approx(1 / 120)
    coord = int(sim.arm_coords()[0, WRIST])
    dof = int(sim.arm_dofs()[0, WRIST])
    targets = sim.control.joint_target_q.numpy()
    goal = targets[coord] + 0.05  # 5652 N m/rad x 0.05 rad = 283 N m asked of a 28 N m drive
    targets[coord] = goal
    sim.control.joint_target_q.assign(targets)
    speeds = []
    for _ in range(12):  # 0.6 s
        sim.step()
        speeds.append(float(sim.state_0.joint_qd.numpy()[dof]))
    # MuJoCo's clamp alone kept the discrete wrist turning at +-h x 28 N m / I, about 2.3 rad/s,
    # flipping every physics step; limited on the implicit step it comes to rest on its target.
    assert abs(speeds[-1]) < 0.01
    assert abs(float(sim.state_0.joint_q.numpy()[coord]) - goal) < 1e-3
