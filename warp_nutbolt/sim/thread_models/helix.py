"""The helix thread model (kernels/helix.py): an engaged nut keeps to the bolt's helix, the
thread's friction acting inside the solver's constraint solve; the bolt is a head and a plain
shank the nut passes through. Runs on the CPU and on CUDA."""

from __future__ import annotations

import math

import newton
import numpy as np
import warp as wp

from warp_nutbolt.assets.nut_bolt_mesh import build_hex_prism
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.kernels.helix import helix_reset_friction_kernel, helix_thread_kernel
from warp_nutbolt.sim.collision_groups import GROUP_BOLT_HELIX, GROUP_NUT, newton_mesh
from warp_nutbolt.sim.thread_models.base import ThreadModel
from warp_nutbolt.sim.thread_models.grip_prism import add_grip_prism


class HelixThread(ThreadModel):
    @staticmethod
    def add_bolt_shapes(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, bolt_xf: wp.transform) -> tuple[int, ...]:
        spec = cfg.nut_bolt
        bolt_cfg = newton.ModelBuilder.ShapeConfig(density=0.0, collision_group=GROUP_BOLT_HELIX, mu=0.5)
        r_minor = 0.5 * spec.major_diameter - 0.625 * 0.5 * math.sqrt(3.0) * spec.pitch
        head = newton_mesh(build_hex_prism(spec.head_across_flats, spec.head_height, 0.0))
        bolt_pos = wp.transform_get_translation(bolt_xf)
        return (
            builder.add_shape_convex_hull(-1, xform=bolt_xf, mesh=head, cfg=bolt_cfg, label="bolt_head"),
            builder.add_shape_cylinder(
                -1,
                xform=wp.transform(bolt_pos + wp.vec3(0.0, 0.0, spec.head_height + 0.5 * spec.shank_length), wp.quat_identity()),
                radius=r_minor,
                half_height=0.5 * spec.shank_length,
                cfg=bolt_cfg,
                label="bolt_shank",
            ),
        )

    @staticmethod
    def add_nut_shape(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, nut_body: int) -> int:
        return add_grip_prism(builder, cfg, nut_body, GROUP_NUT, label="nut")

    def __init__(self, sim):
        super().__init__(sim)
        with wp.ScopedDevice(sim.device):
            self.enabled = wp.ones(sim.cfg.worlds, dtype=wp.int32)
            """1 where the model acts (tests switch single worlds off), int32 (worlds,)."""
        self.spin_dof = self._solver_nut_spin_dof()
        self._stiffen_thread_friction()
        self.after_physics_step(sim.state_0, 0.0)  # switch the thread friction on before the first step

    def _solver_nut_spin_dof(self) -> wp.array:
        """Per world, the solver's DOF index of the nut's spin about its own axis, int32.

        MuJoCo orders a free joint's DOFs as world-frame linear x, y, z, then body-frame angular
        x, y, z; the nut's body z is its axis, Newton's DOF 5 of the joint.
        """
        sim = self.sim
        to_newton = sim.solver.mjc_dof_to_newton_dof.numpy()
        nut_dof = sim.indices.nut_dof.numpy()
        spin = [list(to_newton[w]).index(nut_dof[w] + 5) for w in range(sim.cfg.worlds)]
        with wp.ScopedDevice(sim.device):
            return wp.array(spin, dtype=wp.int32)

    def _stiffen_thread_friction(self) -> None:
        """Make the thread's friction loss nearly hard (impedance 0.999), once, at start-up.

        MuJoCo's default friction-loss impedance (0.9-0.95) lets a DOF creep under any load
        below the friction limit, at a speed that grows with its inverse inertia; for a 33 g
        nut that creep is 0.1 rad/s, a turn a minute. Newton exposes no per-DOF solimp, so we
        write MuJoCo-Warp's own per-world `dof_solimp` for the nut's spin DOF.
        """
        m = self.sim.solver.mjw_model
        solimp = m.dof_solimp.numpy()
        solimp[np.arange(self.sim.cfg.worlds), self.spin_dof.numpy()] = self.sim.cfg.helix.friction_solimp
        m.dof_solimp.assign(solimp)

    def after_physics_step(self, state: newton.State, dt: float) -> None:
        sim, i, mjw_model = self.sim, self.sim.indices, self.sim.solver.mjw_model
        wp.launch(
            helix_thread_kernel,
            dim=sim.cfg.worlds,
            inputs=[self.spec, dt, i.nut_body, i.nut_coord, i.nut_dof, i.bolt_position, self.enabled, self.spin_dof],
            outputs=[state.body_q, state.body_qd, state.joint_q, state.joint_qd, self.engaged, self.thread_angle, mjw_model.dof_frictionloss, mjw_model.dof_damping],
        )

    def after_reset(self, reset: wp.array) -> None:
        mjw_model = self.sim.solver.mjw_model
        wp.launch(
            helix_reset_friction_kernel,
            dim=self.sim.cfg.worlds,
            inputs=[self.spec, reset, self.enabled, self.engaged, self.spin_dof],
            outputs=[mjw_model.dof_frictionloss, mjw_model.dof_damping],
        )
