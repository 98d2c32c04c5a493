"""Gradient-based refinement of the PD stiffness through Newton's differentiable Featherstone solver.

Newton's MuJoCo-Warp path is not differentiable with `wp.Tape`; SolverFeatherstone is. Its PD
drives are explicit, so it needs a step far below the paper's 1/120 s (1/2400 s here: at 1/120 s
the stiff wrist diverges), and it does not model joint friction or the Hand-E's effort limits, so
only the stiffness groups are refined this way (masses enter its inertia buffers outside the
tape). Adam on log(K / K_nominal), the loss of `ArmBatch.cost` at the log's samples.
"""

from __future__ import annotations

import time

import newton
import numpy as np
import warp as wp

from warp_nutbolt.assets.robot import free_robot_builder
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sysid.log import JointLog


@wp.kernel
def stiffness_from_log_factors(theta: wp.array[float], nominal: wp.array[float], group: wp.array[wp.int32], ke: wp.array[float]):
    d = wp.tid()
    g = group[d]
    if g >= 0:
        ke[d] = nominal[d] * wp.exp(theta[g])
    else:
        ke[d] = nominal[d]


@wp.kernel
def tracking_loss(q: wp.array[float], qd: wp.array[float], coords: wp.array[wp.int32], dofs: wp.array[wp.int32],
                  q_log: wp.array[float], qd_log: wp.array[float], scale: float, velocity_weight: float, loss: wp.array[float]):  # fmt: skip
    j = wp.tid()
    e = q[coords[j]] - q_log[j]
    v = qd[dofs[j]] - qd_log[j]
    wp.atomic_add(loss, 0, scale * (e * e + velocity_weight * v * v))


class FeatherstoneArm:
    def __init__(self, cfg: SimConfig = SimConfig(), substeps: int = 20):
        self.cfg, self.substeps = cfg, substeps
        b, arm, grip = free_robot_builder(cfg.robot, cfg.gripper, cfg.scene.start_finger_opening)
        self.model = m = b.finalize(device="cpu", requires_grad=True)
        self.solver = newton.solvers.SolverFeatherstone(m)
        self.coords = wp.array([b.joint_q_start[j] for j in arm.joints], dtype=wp.int32)
        self.dofs = wp.array([b.joint_qd_start[j] for j in arm.joints], dtype=wp.int32)
        group = np.full(m.joint_dof_count, -1, dtype=np.int32)
        group[[b.joint_qd_start[j] for j in arm.joints]] = [0, 0, 0, 1, 1, 1]
        self.group = wp.array(group, dtype=wp.int32)
        self.nominal = wp.array(m.joint_target_ke.numpy(), dtype=float)
        self.q0 = m.joint_q.numpy().copy()
        self.theta = wp.zeros(2, dtype=float, requires_grad=True)
        self.loss = wp.zeros(1, dtype=float, requires_grad=True)

    def _loss(self, log: JointLog, states, controls) -> wp.Tape:
        m, dt = self.model, self.cfg.physics_dt / self.substeps
        n = len(log.time)
        tape = wp.Tape()
        with tape:
            wp.launch(stiffness_from_log_factors, dim=m.joint_dof_count, inputs=[self.theta, self.nominal, self.group], outputs=[m.joint_target_ke])
            i = 0
            for k in range(1, n):
                for _ in range(self.substeps):
                    states[i].clear_forces()
                    self.solver.step(states[i], states[i + 1], controls[k], None, dt)
                    i += 1
                wp.launch(tracking_loss, dim=6, inputs=[states[i].joint_q, states[i].joint_qd, self.coords, self.dofs,
                          self.q_log[k], self.qd_log[k], 1.0 / (6 * n), self.velocity_weight], outputs=[self.loss])  # fmt: skip
        return tape

    def cost_and_gradient(self, log: JointLog, x: np.ndarray, velocity_weight: float = 0.0) -> tuple[float, np.ndarray]:
        """The loss at log-factors x (2,) and its gradient through the tape."""
        self.velocity_weight = velocity_weight
        states, controls = self._prepare(log)
        self.theta.assign(np.asarray(x, dtype=np.float32))
        self.loss.zero_()
        tape = self._loss(log, states, controls)
        tape.backward(self.loss)
        out = float(self.loss.numpy()[0]), self.theta.grad.numpy().astype(np.float64)
        tape.zero()
        return out

    def _prepare(self, log: JointLog):
        m = self.model
        n = len(log.time)
        states = [m.state(requires_grad=True) for _ in range((n - 1) * self.substeps + 1)]
        q = self.q0.copy()
        q[self.coords.numpy()] = log.q[0]
        qd = np.zeros(m.joint_dof_count, dtype=np.float32)
        qd[self.dofs.numpy()] = log.qd[0]
        states[0].joint_q.assign(q)
        states[0].joint_qd.assign(qd)
        newton.eval_fk(m, states[0].joint_q, states[0].joint_qd, states[0])
        controls = []
        for k in range(n):
            c = m.control()
            t = q.copy()
            t[self.coords.numpy()] = log.target[k]
            c.joint_target_q.assign(t)
            controls.append(c)
        self.q_log = [wp.array(log.q[k].astype(np.float32)) for k in range(n)]
        self.qd_log = [wp.array(log.qd[k].astype(np.float32)) for k in range(n)]
        return states, controls

    def refine(self, log: JointLog, x0: np.ndarray, iterations: int = 30, lr: float = 0.05) -> dict:
        """Adam from log-factors x0 (2,); returns the best point, its cost and the history."""
        self.velocity_weight = 0.0
        states, controls = self._prepare(log)
        x = np.asarray(x0, dtype=np.float64).copy()
        mom, var = np.zeros(2), np.zeros(2)
        history, best = [], (np.inf, x.copy())
        start = time.perf_counter()
        for it in range(1, iterations + 1):
            self.theta.assign(x.astype(np.float32))
            self.loss.zero_()
            tape = self._loss(log, states, controls)
            tape.backward(self.loss)
            cost = float(self.loss.numpy()[0])
            grad = self.theta.grad.numpy().astype(np.float64)
            tape.zero()
            history.append(cost)
            if cost < best[0]:
                best = (cost, x.copy())
            mom = 0.9 * mom + 0.1 * grad
            var = 0.999 * var + 0.001 * grad**2
            x = x - lr * (mom / (1 - 0.9**it)) / (np.sqrt(var / (1 - 0.999**it)) + 1e-12)
        return {"x": best[1], "cost": best[0], "history": history, "iterations": iterations, "wall_s": time.perf_counter() - start}
