"""The batched simulator: Newton's MuJoCo-Warp solver, Newton's collision pipeline, our thread model.

One `Simulator` holds the model, two states, a control, the contact buffers and the thread model
(`thread`, warp_nutbolt/sim/thread_models/) with its per-world buffers, all on one device. `step()` advances one policy step
(`cfg.substeps` physics steps of `cfg.physics_dt`); it is graph-captured on first use where the
device allows, so nothing inside may depend on a Python value that changes between calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.kernels.nut_drive import nut_torque_kernel
from warp_nutbolt.kernels.overflow import (
    accumulate_overflow_kernel,
    latch_hydroelastic_overflow_kernel,
    latch_reduction_overflow_kernel,
)
from warp_nutbolt.kernels.solver_state import clear_warmstart_kernel
from warp_nutbolt.sim.captured_step import CapturedStep
from warp_nutbolt.sim.drive_torque_limit import DriveTorqueLimit
from warp_nutbolt.sim.grip_stiction import GripStiction
from warp_nutbolt.sim.memory_preflight import check_worlds_fit
from warp_nutbolt.sim.scene import build_scene
from warp_nutbolt.sim.thread_models import thread_model_class


class CapacityOverflow(RuntimeError):
    """A contact or constraint buffer overflowed: contacts were dropped and the physics is wrong."""


def capacity_overflow_mask() -> int:
    """Overflow bits that mean lost contacts or constraints (not a solver's iteration cap)."""
    import mujoco_warp as mjw

    t = mjw.OverflowType
    bits = newton.solvers.SolverMuJoCo.OverflowBits
    return int(t.NEFC | t.NJMAX_NNZ | t.BROADPHASE | t.NARROWPHASE | t.NVMAX) | int(bits.CONTACT_PIPELINE | bits.SOLVER_NCONMAX)


def quiet_iteration_warnings(solver) -> None:
    """MuJoCo-Warp prints a line per step when a solve hits its iteration cap; that is a
    convergence notice, not lost physics, so keep only the capacity warnings."""
    import mujoco_warp as mjw

    t = mjw.OverflowType
    opt = solver.mjw_model.opt
    opt.warn_overflow = int(opt.warn_overflow) & ~int(t.ITERATIONS | t.LS_ITERATIONS)


@dataclass(frozen=True)
class SceneIndices:
    """Global indices of each world's parts, each shape (worlds,), int32, on device."""

    nut_body: wp.array
    nut_coord: wp.array
    nut_dof: wp.array
    bolt_position: wp.array
    """Bolt base position [m], vec3."""


class Simulator:
    """Batched UR5e + Hand-E + nut/bolt worlds on one device."""

    def __init__(self, cfg: SimConfig, observables: frozenset = frozenset()):
        """`observables`: solver observables wanted beyond overflow (a contact sensor's kinds)."""
        self.cfg = cfg
        check_worlds_fit(cfg)  # before anything is allocated
        self.device = wp.get_device(cfg.device)
        self.scene = build_scene(cfg)
        model = self.model = self.scene.model
        worlds = cfg.worlds
        thread_model = thread_model_class(cfg.thread)
        per_world = thread_model.contacts_per_world(cfg)
        # Mesh contact needs a triangle-pair budget for every world's threaded nut on its bolt.
        pairs = thread_model.triangle_pairs_per_world(cfg)
        pairs = pairs * worlds if pairs is not None else None
        self.collision = newton.CollisionPipeline(
            model,
            rigid_contact_max=per_world * worlds,
            broad_phase="nxn",
            max_triangle_pairs=pairs,
            deterministic=cfg.sorts_contacts,
            sdf_hydroelastic_config=thread_model.hydroelastic_config(cfg),
            speculative_contact_gap_max=cfg.speculative_gap_max if cfg.speculative_contacts else None,
        )
        self.contacts = self.collision.contacts()
        # Size MuJoCo's buffers for the contact count: 3 rows per pyramid-free elliptic contact
        # (normal + 2 friction, condim 3) plus joint limits, friction loss and the finger coupling.
        self.solver = newton.solvers.SolverMuJoCo(
            model,
            use_mujoco_contacts=False,
            solver="newton",
            integrator=cfg.integrator,
            cone="elliptic",
            impratio=cfg.impratio,
            nconmax=per_world,
            njmax=6 * per_world + 4 * model.joint_dof_count // worlds,
            iterations=cfg.solver_iterations,
            ls_iterations=cfg.solver_ls_iterations,
            strict_capacity=True,
            use_speculative_contacts=cfg.speculative_contacts,
        )
        quiet_iteration_warnings(self.solver)
        kinds = {self.solver.ObservableKind.OVERFLOW, *observables}
        self.observables = self.solver.observables(kinds, contacts=self.contacts)
        self.overflow_mask = capacity_overflow_mask()
        self.state_0 = model.state()
        self.state_1 = model.state()
        self.control = model.control()
        newton.eval_fk(model, model.joint_q, model.joint_qd, self.state_0)
        self.control.joint_target_q.assign(model.joint_q)  # hold the start pose
        self.drive_limit = DriveTorqueLimit(self)

        s = self.scene
        with wp.ScopedDevice(self.device):
            self.indices = SceneIndices(
                nut_body=wp.array(s.body_index(s.layout.nut_body), dtype=wp.int32),
                nut_coord=wp.array(s.coord_index(self._nut_coord_local()), dtype=wp.int32),
                nut_dof=wp.array(s.dof_index(self._nut_dof_local()), dtype=wp.int32),
                bolt_position=wp.array(s.bolt_positions().astype(np.float32), dtype=wp.vec3),
            )
            self.nut_torque = wp.zeros(worlds, dtype=float)
            """External torque about the bolt axis applied to each world's nut [N m], float32."""
            self.nut_spin_limit = wp.full(worlds, float("inf"), dtype=float)
            """Spin about the bolt axis [rad/s] beyond which `nut_torque` is cut (kernels/nut_drive.py), float32."""
            self.overflow_seen = wp.zeros(worlds, dtype=wp.int32)
            self.reduction_overflow_seen = wp.zeros(1, dtype=wp.int32)
            self.hydroelastic_overflow_seen = wp.zeros(1, dtype=wp.int32)
        self._nut_spin_inertia = float(self.scene.nut.inertia[2, 2])
        self.thread = thread_model(self)
        self._stiffen_grip_contacts()
        self.stiction = GripStiction(self) if cfg.gripper.stiction else None
        self._step = CapturedStep(self.policy_step, self.device, cfg.graph_capture)
        self.physics_steps = 0

    def _stiffen_grip_contacts(self) -> None:
        """Give the finger pads and the nut `gripper.grip_solimp`, once, at start-up.

        MuJoCo takes a contact's impedance from its geoms; Newton's builder sets no per-shape
        solimp, so we write MuJoCo-Warp's per-world `geom_solimp` for those geoms.
        """
        m = self.solver.mjw_model
        solimp = m.geom_solimp.numpy()
        solimp[self.pad_and_nut_geoms()] = self.cfg.gripper.grip_solimp
        m.geom_solimp.assign(solimp)

    def _nut_coord_local(self) -> int:
        joint = self._nut_joint_local()
        return int(self.model.joint_q_start.numpy()[joint])

    def _nut_dof_local(self) -> int:
        return int(self.model.joint_qd_start.numpy()[self._nut_joint_local()])

    def _nut_joint_local(self) -> int:
        child = self.model.joint_child.numpy()[: self.scene.layout.joints]
        return int(np.flatnonzero(child == self.scene.layout.nut_body)[0])

    # --- stepping -------------------------------------------------------------------------

    def physics_step(self, collide: bool = True) -> None:
        """One physics step of `cfg.physics_dt`; swaps state_0 and state_1. `collide=False` keeps
        the last step's contact set (`SimConfig.collision_interval`)."""
        dt = self.cfg.physics_dt
        wp.launch(
            nut_torque_kernel,
            dim=self.cfg.worlds,
            inputs=[self.indices.nut_body, self.nut_torque, self.nut_spin_limit, self.state_0.body_qd, self._nut_spin_inertia, dt],
            outputs=[self.state_0.body_f],
        )
        if collide:
            # The contact set serves until the next collision run: grow speculative gaps over that horizon.
            self.collision.collide(self.state_0, self.contacts, dt=dt * self.cfg.collision_interval)
        # Newton's narrow phase drops mesh contacts when its reduction buffer is full and only
        # prints a warning (a GPU run lost millions this way, docs/performance.md): latch it.
        wp.launch(latch_reduction_overflow_kernel, dim=1, inputs=[self.contacts.contact_counters], outputs=[self.reduction_overflow_seen])
        hydro = getattr(self.collision, "hydroelastic_sdf", None)
        if collide and hydro is not None:  # its buffers drop contacts with a printed warning too
            counts, maxes = hydro.iso_buffer_counts, hydro.iso_max_dims
            wp.launch(
                latch_hydroelastic_overflow_kernel,
                dim=1,
                inputs=[
                    counts[0], hydro.max_num_blocks_broad, counts[1], maxes[0], counts[2], maxes[1], counts[3], maxes[2],
                    counts[4], hydro.max_num_iso_voxels, hydro.contact_reduction.contact_count, hydro.max_num_face_contacts,
                    hydro.contact_reduction.reducer.ht_insert_failures,
                ],
                outputs=[self.hydroelastic_overflow_seen],
            )  # fmt: skip
        if self.stiction is not None:
            self.stiction.update(self.state_0)
        self.drive_limit.limit(self.control, self.state_0)
        self.solver.step(self.state_0, self.state_1, self.drive_limit.control, self.contacts, dt, observables=self.observables)
        wp.launch(accumulate_overflow_kernel, dim=self.cfg.worlds, inputs=[self.observables.overflow, self.overflow_mask], outputs=[self.overflow_seen])
        self.thread.after_physics_step(self.state_1, dt)
        self.state_0, self.state_1 = self.state_1, self.state_0

    def policy_step(self, before_substep=None) -> None:
        """`cfg.substeps` physics steps, calling `before_substep(k)` before step k (to set targets)."""
        for k in range(self.cfg.substeps):
            if before_substep is not None:
                before_substep(k)
            self.physics_step(collide=k % self.cfg.collision_interval == 0)
        if self.cfg.substeps % 2:
            # Keep state_0 the same array after every policy step, as a captured graph needs.
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0

    def step(self) -> None:
        """Advance one policy step (`cfg.substeps` physics steps). No host synchronisation.

        The first call runs eagerly (compiling every kernel) and then records the step into a
        graph without executing it; later calls replay the graph. Warp graphs work on the CPU
        too, where replay skips Python and cut our policy step ~18x (4 worlds, see docs/performance.md).
        """
        self._step()
        self.physics_steps += self.cfg.substeps

    @property
    def graph_captured(self) -> bool:
        """Whether `step` replays a captured graph."""
        return self._step.captured

    def after_reset(self, reset: wp.array) -> None:
        """After a masked reset wrote the flagged worlds' start (int32 flags, worlds): the thread
        model's and the solver's own state for them."""
        self.thread.after_reset(reset)
        if self.stiction is not None:
            self.stiction.after_reset(reset, self.state_0)
        wp.launch(clear_warmstart_kernel, dim=self.cfg.worlds, inputs=[reset, self.solver.mjw_data.qacc_warmstart])

    def state_arrays(self) -> dict:
        """Every device array of the simulator that a step reads and writes: bodies, joints,
        targets, the thread model's state and the solver's, overflow latches."""
        mjw_model = self.solver.mjw_model
        return {
            "joint_q": self.state_0.joint_q,
            "joint_qd": self.state_0.joint_qd,
            "body_q": self.state_0.body_q,
            "body_qd": self.state_0.body_qd,
            "joint_target_q": self.control.joint_target_q,
            **self.thread.state_arrays(),
            "nut_torque": self.nut_torque,
            "nut_spin_limit": self.nut_spin_limit,
            "overflow_seen": self.overflow_seen,
            "reduction_overflow_seen": self.reduction_overflow_seen,
            "hydroelastic_overflow_seen": self.hydroelastic_overflow_seen,
            "dof_frictionloss": mjw_model.dof_frictionloss,
            "dof_damping": mjw_model.dof_damping,
            "qacc_warmstart": self.solver.mjw_data.qacc_warmstart,
            # The drive torque limit reads the mass matrix of the last step's forward pass.
            "mass_matrix": self.solver.mjw_data.M,
        }

    def check_capacity(self) -> None:
        """Raise CapacityOverflow if any world overflowed a contact or constraint buffer (one sync)."""
        if self.reduction_overflow_seen.numpy()[0]:
            raise CapacityOverflow(
                "Newton's contact reduction dropped mesh contact candidates (its buffer was full); raise "
                f"sdf.triangle_pairs_per_world (now {self.cfg.sdf.triangle_pairs_per_world})"
            )
        if self.hydroelastic_overflow_seen.numpy()[0]:
            raise CapacityOverflow(
                "Newton's hydroelastic contact overflowed a buffer and dropped contacts; raise "
                f"sdf.hydroelastic_buffer_multiplier (now {self.cfg.sdf.hydroelastic_buffer_multiplier})"
            )
        seen = self.overflow_seen.numpy()
        bad = np.flatnonzero(seen)
        if bad.size:
            raise CapacityOverflow(
                f"contact/constraint buffers overflowed in {bad.size} world(s) (first: world {bad[0]}, bits "
                f"{seen[bad[0]]:#x}); raise contacts_per_world (now {self.thread.contacts_per_world(self.cfg)})"
            )

    # --- host-side views (each is one device-to-host copy; not for the hot loop) ------------

    def nut_pose(self) -> np.ndarray:
        """Nut pose in its bolt's frame per world: position [m] (3) + xyzw quaternion, shape (worlds, 7)."""
        q = self.state_0.body_q.numpy()[self.indices.nut_body.numpy()].astype(np.float64)
        q[:, :3] -= self.indices.bolt_position.numpy()
        return q

    def thread_turns(self) -> np.ndarray:
        """Turns of the nut along the thread since the start, shape (worlds,)."""
        return self.thread.turns()

    def arm_coords(self) -> np.ndarray:
        """joint_q / joint_target_q index of each arm joint per world, shape (worlds, 6), int32."""
        starts = self.model.joint_q_start.numpy()
        return np.stack([self.scene.coord_index(int(starts[j])) for j in self.scene.layout.arm.joints], axis=1)

    def arm_dofs(self) -> np.ndarray:
        """joint_qd index of each arm joint per world, shape (worlds, 6), int32."""
        starts = self.model.joint_qd_start.numpy()
        return np.stack([self.scene.dof_index(int(starts[j])) for j in self.scene.layout.arm.joints], axis=1)

    def finger_coords(self) -> np.ndarray:
        """joint_q index of both fingers per world, shape (worlds, 2), int32."""
        starts = self.model.joint_q_start.numpy()
        return np.stack([self.scene.coord_index(int(starts[j])) for j in self.scene.layout.gripper.finger_joints], axis=1)

    def pad_shapes(self) -> list[int]:
        """The fingers' pad shapes among their shapes (not the stems), as local shape indices."""
        labels = self.model.shape_label
        return [int(s) for s in self.scene.layout.gripper.finger_shapes if "hande_pad" in labels[int(self.scene.shape_index(s)[0])]]

    def pad_and_nut_geoms(self) -> np.ndarray:
        """Where MuJoCo-Warp's per-world geom arrays hold the finger pads and the nut: a mask of
        shape (worlds, geoms), bool."""
        return self.geoms_of([*self.pad_shapes(), self.scene.layout.nut_shape], "pad and nut")

    def geoms_of(self, local_shapes, what: str) -> np.ndarray:
        """Where MuJoCo-Warp's per-world geom arrays hold these shapes of every world (indices
        within one world): a mask of shape (worlds, geoms), bool; `what` names them in the error
        if a shape has no geom."""
        wanted = np.concatenate([self.scene.shape_index(int(s)) for s in local_shapes])
        hit = np.isin(self.solver.mjc_geom_to_newton_shape.numpy(), wanted)
        if hit.sum() != len(wanted):
            raise RuntimeError(f"found {hit.sum()} MuJoCo geoms for {len(wanted)} {what} shapes")
        return hit

    def finger_dofs(self) -> np.ndarray:
        """joint_qd index of both fingers per world, shape (worlds, 2), int32."""
        starts = self.model.joint_qd_start.numpy()
        return np.stack([self.scene.dof_index(int(starts[j])) for j in self.scene.layout.gripper.finger_joints], axis=1)

    def set_nut_torque(self, torque, spin_limit: float = float("inf")) -> None:
        """External torque about each world's bolt axis on its nut [N m], scalar or shape (worlds,),
        cut where it would turn the nut faster than `spin_limit` [rad/s] (default: never)."""
        t = np.broadcast_to(np.asarray(torque, dtype=np.float32), (self.cfg.worlds,))
        self.nut_torque.assign(t)
        self.nut_spin_limit.fill_(float(spin_limit))


