"""P copies of the arm, one particle's parameters each, replaying the same commanded targets.

The arm and gripper without collision shapes (a log of free motion needs none), on Newton's
MuJoCo-Warp solver at the simulator's physics step; each world's stiffness, friction and masses
are written into Newton's model arrays and pushed to the solver's per-world copies with
`notify_model_changed`.
"""

from __future__ import annotations

import functools

import newton
import numpy as np
import warp as wp

from warp_nutbolt.assets.robot import free_robot_builder
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.kernels.log_replay import next_sample_kernel, record_arm_state_kernel, set_log_targets_kernel
from warp_nutbolt.sim.captured_step import CapturedStep
from warp_nutbolt.sysid.log import JointLog

VELOCITY_WEIGHT = 0.01
"""Cost = mean squared position error [rad^2] + this x mean squared velocity error [(rad/s)^2]."""


def residual_vector(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Rows [P, 12 T] from positions and velocities [P, T, 6] (or their errors): positions and
    sqrt(VELOCITY_WEIGHT) x velocities, over sqrt(6 T)."""
    n = np.sqrt(q[0].size)
    return np.concatenate([q.reshape(len(q), -1), np.sqrt(VELOCITY_WEIGHT) * qd.reshape(len(q), -1)], axis=1) / n


class ArmBatch:
    def __init__(self, particles: int, cfg: SimConfig = SimConfig()):
        """One world per particle, on `cfg.device`."""
        self.cfg, self.particles = cfg, particles
        world, arm, grip = free_robot_builder(cfg.robot, cfg.gripper, cfg.scene.start_finger_opening)
        scene = newton.ModelBuilder()
        scene.replicate(world, particles)
        self.model = m = scene.finalize(device=cfg.device)
        # No collision shapes: MuJoCo's own (empty) collision stage is all the contact handling needed.
        self.solver = newton.solvers.SolverMuJoCo(m, use_mujoco_contacts=True, solver="newton", integrator="implicitfast", iterations=cfg.solver_iterations)
        self.state_0, self.state_1, self.control = m.state(), m.state(), m.control()
        nb, nq, nd = world.body_count, world.joint_coord_count, world.joint_dof_count
        w = np.arange(particles)[:, None]
        self.arm_coords = w * nq + np.array([world.joint_q_start[j] for j in arm.joints])[None]
        self.arm_dofs = w * nd + np.array([world.joint_qd_start[j] for j in arm.joints])[None]
        self.link_bodies = w * nb + np.array(arm.links)[None]
        self.gripper_bodies = w * nb + np.array([grip.housing, *grip.fingers])[None]
        self.base_mass = m.body_mass.numpy().copy()
        self.base_inertia = m.body_inertia.numpy().copy()
        self.q0 = m.joint_q.numpy().copy()
        self.gripper_nominal = cfg.gripper.mass
        self._replay = None

    def set_particles(self, values: list[dict]) -> None:
        """values[p]: every parameter by name (ParamSpace.full) for particle p."""
        ke, fr = self.model.joint_target_ke.numpy(), self.model.joint_friction.numpy()
        mass, inertia = self.base_mass.copy(), self.base_inertia.copy()
        robot = self.cfg.robot
        for p, v in enumerate(values):
            for j in range(6):
                group = "j1-3" if j < 3 else "j4-6"
                ke[self.arm_dofs[p, j]] = v[f"stiffness_{group}"]
                fr[self.arm_dofs[p, j]] = v[f"friction_{group}"]
                b = self.link_bodies[p, j]
                s = v[f"mass_link{j + 1}"] / robot.link_masses[j]
                mass[b] *= s
                inertia[b] *= s
            s = v["mass_gripper"] / self.gripper_nominal
            mass[self.gripper_bodies[p]] *= s
            inertia[self.gripper_bodies[p]] *= s
        m = self.model
        m.joint_target_ke.assign(ke)
        m.joint_friction.assign(fr)
        m.body_mass.assign(mass)
        m.body_inv_mass.assign(np.where(mass > 0, 1.0 / np.maximum(mass, 1e-12), 0.0).astype(np.float32))
        m.body_inertia.assign(inertia)
        m.body_inv_inertia.assign(np.linalg.inv(inertia.astype(np.float64)).astype(np.float32))
        self.solver.notify_model_changed(newton.ModelFlags.JOINT_DOF_PROPERTIES | newton.ModelFlags.BODY_INERTIAL_PROPERTIES)

    def rollout(self, log: JointLog) -> tuple[np.ndarray, np.ndarray]:
        """Replay the log's targets from its first measured state; returns q, qd [P, T, 6]."""
        P = self.particles
        return self.rollout_targets(np.broadcast_to(log.target, (P, *log.target.shape)), np.broadcast_to(log.q[0], (P, 6)), np.broadcast_to(log.qd[0], (P, 6)))

    def rollout_targets(self, targets: np.ndarray, q0: np.ndarray, qd0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each world p tracks its own targets [P, T, 6] from q0[p], qd0[p] [P, 6]; returns q, qd [P, T, 6].

        Sample 0 is the start state; each later sample is one physics step under that sample's
        target. After one eager step, the step is one captured graph (re-captured only when T changes): on the CPU,
        replay skips Python's per-kernel launch cost, which dominates a step of a few worlds.
        """
        m, T = self.model, targets.shape[1]
        self.solver.reset(self.state_0)  # clears MuJoCo's warm start from the previous rollout
        q = self.q0.copy()
        q[self.arm_coords] = q0
        qd = np.zeros(m.joint_dof_count, dtype=np.float32)
        qd[self.arm_dofs] = qd0
        self.state_0.joint_q.assign(q)
        self.state_0.joint_qd.assign(qd)
        newton.eval_fk(m, self.state_0.joint_q, self.state_0.joint_qd, self.state_0)
        self.control.joint_target_q.assign(q)  # the finger targets; the arm's are set per sample
        if self._replay is None or self._replay["T"] != T:
            self._replay = self._replay_buffers(T)
        r = self._replay
        r["targets"].assign(np.ascontiguousarray(targets, dtype=np.float32))
        r["sample"].assign(np.zeros(1, dtype=np.int32))
        self._record(r)  # sample 0: the start state
        r["sample"].assign(np.ones(1, dtype=np.int32))
        for _ in range(1, T):
            r["step"]()
        return r["q"].numpy().astype(np.float64), r["qd"].numpy().astype(np.float64)

    def _replay_buffers(self, T: int) -> dict:
        dev, P = self.cfg.device, self.particles
        r = {
            "T": T,
            "sample": wp.zeros(1, dtype=int, device=dev),
            "targets": wp.zeros((P, T, 6), dtype=float, device=dev),
            "q": wp.zeros((P, T, 6), dtype=float, device=dev),
            "qd": wp.zeros((P, T, 6), dtype=float, device=dev),
            "coords": wp.array(self.arm_coords.astype(np.int32), dtype=int, device=dev),
            "dofs": wp.array(self.arm_dofs.astype(np.int32), dtype=int, device=dev),
        }
        r["step"] = CapturedStep(functools.partial(self._replay_step, r), dev, self.cfg.graph_capture)
        return r

    def _record(self, r: dict) -> None:
        wp.launch(record_arm_state_kernel, dim=(self.particles, 6), inputs=[r["sample"], r["coords"], r["dofs"], self.state_0.joint_q, self.state_0.joint_qd], outputs=[r["q"], r["qd"]], device=self.cfg.device)

    def _replay_step(self, r: dict) -> None:
        wp.launch(set_log_targets_kernel, dim=(self.particles, 6), inputs=[r["sample"], r["targets"], r["coords"]], outputs=[self.control.joint_target_q], device=self.cfg.device)
        self.solver.step(self.state_0, self.state_1, self.control, None, self.cfg.physics_dt)
        self.state_0.assign(self.state_1)  # state_0 stays the same arrays, as the captured graph needs
        self._record(r)
        wp.launch(next_sample_kernel, dim=1, inputs=[r["sample"]], device=self.cfg.device)

    def residuals(self, log: JointLog) -> np.ndarray:
        """Per particle [P, 12 T]: the errors against the log, stacked by `residual_vector`, so that
        a row's squared norm is the cost."""
        q, qd = self.rollout(log)
        return residual_vector(q - log.q[None], qd - log.qd[None])

    def cost(self, log: JointLog) -> np.ndarray:
        """Per particle: mean squared position error + VELOCITY_WEIGHT x mean squared velocity error."""
        r = self.residuals(log)
        return np.einsum("pn,pn->p", r, r)
