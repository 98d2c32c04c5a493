"""The arm's torque limits applied to the force of the implicit step, not to the force at its start.

MuJoCo decides whether an actuator (or a joint's `actfrcrange`) clamps from the force at the
start of the step, K (target - q) - D v, and then leaves a clamped drive out of its integrator's
metric, so for that step the drive is a constant torque. The integrators solve a drive that is
not clamped implicitly: the force it exerts over the step is the start force scaled by
I / (I + h D + h^2 K) (discrete, whose start force also carries -h K v; implicitfast has no K
term). With the UR5e's identified
stiffness at the paper's 1/120 s that factor is about 1/8 for the wrist, so a start force just
past 28 N m stands for 3.5 N m over the step: MuJoCo applies 28, the joint overshoots, and
the next step clamps the other way. The drive locks into a two-step cycle between its limits
that nothing damps (docs/grip.md has the measurements: it shakes a held nut out of the pads).

This module takes MuJoCo's clamp off the arm's drives and limits their PD targets instead, once
per physics step: the start force is clamped to +-effort x (I + h D + h^2 K) / I, which is the
implicit step's force clamped to +-effort. A drive asked for more than its limit accelerates at
effort / I, as a torque-limited joint does; one asked for less is the implicit PD it was. I is
the joint's diagonal entry of MuJoCo's joint-space mass matrix at the step's start (armature
included); the other joints' coupling is left out, which the drives' h D + h^2 K dominates.
"""

from __future__ import annotations

import copy

import numpy as np
import warp as wp

from warp_nutbolt.config.errors import ConfigError

METRIC_TERMS = {"discrete": (1.0, 1.0), "implicitfast": (1.0, 0.0), "euler": (0.0, 0.0)}
"""Per integrator: whether MuJoCo's metric carries the drives' h D and h^2 K (1) or not (0).
Euler integrates actuator damping explicitly."""


@wp.kernel
def limit_drive_targets_kernel(
    arm_coords: wp.array2d[wp.int32],
    arm_dofs: wp.array2d[wp.int32],
    mass_diagonal: wp.array[wp.int32],
    mass_matrix: wp.array2d[float],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    stiffness: wp.array[float],
    damping: wp.array[float],
    effort: wp.array[float],
    damping_step: float,
    stiffness_step2: float,
    stiffness_shift: float,
    target_in: wp.array[float],
    target_out: wp.array[float],
):
    w, j = wp.tid()
    coord = arm_coords[w, j]
    dof = arm_dofs[w, j]
    k = stiffness[j]
    d = damping[j]
    inertia = wp.max(mass_matrix[w, mass_diagonal[j]], 1.0e-9)  # before MuJoCo's first forward pass: no limit
    scale = (inertia + damping_step * d + stiffness_step2 * k) / inertia
    q = joint_q[coord]
    v = joint_qd[dof]
    # discrete also shifts the stiffness force by -h K v, to where the step will take the joint.
    speed_gain = d + stiffness_shift * k
    start_force = k * (target_in[coord] - q) - speed_gain * v
    limit = effort[j] * scale
    target_out[coord] = q + (wp.clamp(start_force, -limit, limit) + speed_gain * v) / k


class DriveTorqueLimit:
    """Limits `sim`'s arm drive targets each physics step; owns the control the solver reads."""

    def __init__(self, sim):
        cfg = sim.cfg
        if cfg.integrator not in METRIC_TERMS:
            raise ConfigError(f"integrator={cfg.integrator!r} has no drive torque limit here; choose one of {sorted(METRIC_TERMS)}")
        solver = sim.solver
        robot = cfg.robot
        arm_joints = list(sim.scene.layout.arm.joints)
        arm_dofs = sim.arm_dofs()
        # MuJoCo's per-world dof order (world 0's Newton dofs are the local ones) and its sparse
        # mass matrix's diagonal (each row ends on it).
        mjc_to_newton = solver.mjc_dof_to_newton_dof.numpy()[0]
        mjc_dofs = [int(np.flatnonzero(mjc_to_newton == dof)[0]) for dof in arm_dofs[0]]
        mj = solver.mj_model
        diagonal = (mj.M_rowadr + mj.M_rownnz - 1)[mjc_dofs]
        # MuJoCo's own clamps would act on the start force: lift them from the arm's joints.
        mjw = solver.mjw_model
        limited = mjw.jnt_actfrclimited.numpy()
        mjc_joints = solver.mjc_jnt_to_newton_jnt.numpy()[0]
        for joint in arm_joints:
            limited[int(np.flatnonzero(mjc_joints == joint)[0])] = False
        mjw.jnt_actfrclimited.assign(limited)
        use_damping, use_stiffness = METRIC_TERMS[cfg.integrator]
        h = cfg.physics_dt
        self.damping_step = use_damping * h
        self.stiffness_step2 = use_stiffness * h * h
        self.stiffness_shift = use_stiffness * h
        self.worlds = cfg.worlds
        self.solver = solver
        with wp.ScopedDevice(sim.device):
            self.arm_coords = wp.array(sim.arm_coords(), dtype=wp.int32)
            self.arm_dofs = wp.array(arm_dofs, dtype=wp.int32)
            self.mass_diagonal = wp.array(diagonal.astype(np.int32), dtype=wp.int32)
            self.stiffness = wp.array([robot.joint_stiffness(j) for j in range(6)], dtype=float)
            self.damping = wp.array([robot.joint_damping(j) for j in range(6)], dtype=float)
            self.effort = wp.array(robot.effort_limit, dtype=float)
        self.control = copy.copy(sim.control)
        """What the solver reads: `sim.control` with the arm's targets limited (its own target array)."""
        self.control.joint_target_q = wp.clone(sim.control.joint_target_q)

    def limit(self, commanded, state) -> None:
        """Write `commanded.joint_target_q`, the arm's targets limited at `state`, into `self.control`."""
        wp.copy(self.control.joint_target_q, commanded.joint_target_q)
        wp.launch(
            limit_drive_targets_kernel,
            dim=(self.worlds, 6),
            inputs=[
                self.arm_coords, self.arm_dofs, self.mass_diagonal, self.solver.mjw_data.M, state.joint_q, state.joint_qd,
                self.stiffness, self.damping, self.effort, self.damping_step, self.stiffness_step2, self.stiffness_shift,
                commanded.joint_target_q,
            ],
            outputs=[self.control.joint_target_q],
        )  # fmt: skip
