"""Static friction for the held nut: a weld from the gripper to the nut while both pads hold it.

MuJoCo's friction rows steer the relative *velocity* of two surfaces towards zero; nothing in
them remembers where the surfaces were. Pads that swing with the wrist accelerate, so a squeezed
nut slips a little against them on every step and what it slipped is never undone: it creeps
out of the grip at a rate the physics step sets, well inside the friction cone (docs/grip.md,
"Found: the held nut creeps"). A real pad that grips does not slip at all below mu N.

This module gives the grip that position-level hold. Each physics step, after the contacts are
found, a world that was not holding its nut takes it when:

- the nut is between the pads: their gap is at least `BETWEEN_PADS` of its width across flats
  (closed fingers pushing it with their outside touch it with both pads too);
- the pads of both fingers touch it;
- the fingers have come to rest on it: a weld taken while they still close would stop the
  squeeze where it stood;
- their drives squeeze it (the fingers' targets inside the pads' gap).

Its weld from the gripper's housing to the nut (added by the scene, off) is then switched on at
the two bodies' pose of that moment, and the friction of its pads and nut is taken down to
`HELD_FRICTION`: friction rows beside the weld keep dragging the nut (docs/grip.md measured a
weld beside them changing nothing). It lets go when its fingers' targets open to the gap the pads
had when they took the nut, so that the drives no longer squeeze it: the weld goes off and the
friction comes back. Not when one pad loses its contacts for a moment, nor when the swing pushes
the pads apart a little: a frictionless nut let go in mid-swing flies out of the pads before the
next step can take it again (docs/grip.md). A nut pushed by the fingers' outside, or by one pad,
is never welded and slides as before.

What the weld does not model: a real grip slips once the load passes mu N (46 N of squeeze at
the preset's grip command). The weld holds whatever the load; the task's loads (the nut's weight,
the thread's turning torque) stay far below it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

HELD_FRICTION = 1.0e-4
"""Friction coefficient of the pads and nut while welded [-]: MuJoCo's elliptic cone wants one
above zero, and a contact takes the larger of its two geoms' so both go down."""

BETWEEN_PADS = 0.9
"""The pads' gap, as a fraction of the nut's width across flats, at and above which the nut they
both touch lies between them (the squeeze sinks them well under a millimetre into it) [-]."""

TAKE_SPEED = 0.005
"""The fingers have come to rest on the nut when their two speeds add up to less than this [m/s]."""

MJ_WELD = 1
"""MuJoCo's mjEQ_WELD."""

HARD_WELD_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""A weld's impedance near one whatever its violation (d0, dmax, width, mid, power) [-]."""


def harden_weld(mjw_model, weld: int, physics_dt: float) -> None:
    """Make MuJoCo-Warp's equality `weld` as stiff as MuJoCo admits at this step, in every world:
    its time constant at the floor of two physics steps, its impedance `HARD_WELD_SOLIMP`."""
    solref, solimp = mjw_model.eq_solref.numpy(), mjw_model.eq_solimp.numpy()
    solref[:, weld] = [2.0 * physics_dt, 1.0]
    solimp[:, weld] = HARD_WELD_SOLIMP
    mjw_model.eq_solref.assign(solref)
    mjw_model.eq_solimp.assign(solimp)


EQ_DATA_LENGTH = 12
eq_data_row = wp.types.vector(length=EQ_DATA_LENGTH, dtype=wp.float32)
"""One equality's numeric data in MuJoCo-Warp (mjNEQDATA floats, padded)."""


@wp.kernel
def count_pad_touches_kernel(
    contact_count: wp.array[wp.int32],
    shape0: wp.array[wp.int32],
    shape1: wp.array[wp.int32],
    point0: wp.array[wp.vec3],
    point1: wp.array[wp.vec3],
    normal: wp.array[wp.vec3],
    margin0: wp.array[float],
    margin1: wp.array[float],
    shape_body: wp.array[wp.int32],
    shape_world: wp.array[wp.int32],
    body_q: wp.array[wp.transform],
    pad_finger: wp.array[wp.int32],
    is_nut: wp.array[wp.int32],
    touches: wp.array2d[wp.int32],
):
    i = wp.tid()
    if i >= contact_count[0]:
        return
    a = shape0[i]
    b = shape1[i]
    if a < 0 or b < 0:
        return
    finger = int(-1)
    if pad_finger[a] >= 0 and is_nut[b] != 0:
        finger = pad_finger[a]
    elif pad_finger[b] >= 0 and is_nut[a] != 0:
        finger = pad_finger[b]
    if finger < 0:
        return
    p0 = wp.transform_point(body_q[shape_body[a]], point0[i])
    p1 = wp.transform_point(body_q[shape_body[b]], point1[i])
    # Newton's contact points lie on the shapes' cores; their thicknesses are the margins.
    if wp.dot(normal[i], p1 - p0) - margin0[i] - margin1[i] < 0.0:
        wp.atomic_add(touches, shape_world[a], finger, 1)


@wp.kernel
def stick_or_release_kernel(
    touches: wp.array2d[wp.int32],
    reset: wp.array[wp.int32],
    use_reset: int,
    housing_body: wp.array[wp.int32],
    nut_body: wp.array[wp.int32],
    body_q: wp.array[wp.transform],
    finger_coords: wp.array2d[wp.int32],
    finger_dofs: wp.array2d[wp.int32],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    joint_target_q: wp.array[float],
    min_gap: float,
    weld: int,
    geoms: wp.array2d[wp.int32],
    free_friction: wp.array2d[wp.vec3],
    held: wp.array[wp.int32],
    taken_opening: wp.array[float],
    eq_data: wp.array2d(dtype=eq_data_row),
    eq_active: wp.array2d[wp.bool],
    geom_friction: wp.array2d[wp.vec3],
):
    w = wp.tid()
    at_rest = wp.abs(joint_qd[finger_dofs[w, 0]]) + wp.abs(joint_qd[finger_dofs[w, 1]]) < TAKE_SPEED
    opening = joint_q[finger_coords[w, 0]] + joint_q[finger_coords[w, 1]]  # the pads' gap (assets/hand_e.py)
    target = joint_target_q[finger_coords[w, 0]] + joint_target_q[finger_coords[w, 1]]
    squeezing = target < opening
    both = touches[w, 0] > 0 and touches[w, 1] > 0 and at_rest and squeezing and opening >= min_gap
    touches[w, 0] = 0
    touches[w, 1] = 0
    let_go = target >= taken_opening[w]
    if use_reset != 0:
        if reset[w] == 0:
            return
        both = False  # a world just reset lets go; its next step takes the nut afresh
        let_go = True
    if both and held[w] == 0:
        rel = wp.transform_multiply(wp.transform_inverse(body_q[housing_body[w]]), body_q[nut_body[w]])
        p = wp.transform_get_translation(rel)
        q = wp.transform_get_rotation(rel)
        # MuJoCo's weld data: anchor on the second body, the second body's pose in the first
        # (quaternion w first), torque scale.
        data = eq_data[w, weld]
        for k in range(3):
            data[k] = 0.0
            data[3 + k] = p[k]
        data[6] = q[3]
        data[7] = q[0]
        data[8] = q[1]
        data[9] = q[2]
        data[10] = 1.0
        eq_data[w, weld] = data
        eq_active[w, weld] = True
        for k in range(geoms.shape[1]):
            geom_friction[w, geoms[w, k]] = wp.vec3(HELD_FRICTION, HELD_FRICTION, HELD_FRICTION)
        held[w] = 1
        taken_opening[w] = opening
    elif let_go and held[w] != 0:
        eq_active[w, weld] = False
        for k in range(geoms.shape[1]):
            geom_friction[w, geoms[w, k]] = free_friction[w, k]
        held[w] = 0


class GripStiction:
    """The weld of `HandEParams.stiction` for every world of a Simulator, switched each physics step.

    To the housing, not a finger: a weld to a finger closes a loop through the other finger's
    contact and the fingers' coupling, and under the wrist's swing the solver let their gap swing
    by millimetres (docs/grip.md)."""

    def __init__(self, sim):
        from warp_nutbolt.sim.scene import STICTION_WELD

        scene, model, solver = sim.scene, sim.model, sim.solver
        lay = scene.layout
        worlds = sim.cfg.worlds
        mjw_model = solver.mjw_model
        # MuJoCo's model has other welds, off, each from a body to the world; this one joins two
        # moving bodies.
        mj = solver.mj_model
        welds = [i for i in np.flatnonzero(mj.eq_type == MJ_WELD) if mj.eq_obj1id[i] != 0 and mj.eq_obj2id[i] != 0]
        if len(welds) != 1:
            raise RuntimeError(f"gripper.stiction: expected one weld between two bodies, {STICTION_WELD!r}; found {len(welds)}")
        self.weld = int(welds[0])
        if mjw_model.eq_data.shape[0] != worlds or mjw_model.geom_friction.shape[0] != worlds:
            raise RuntimeError("gripper.stiction needs MuJoCo-Warp's eq_data and geom_friction per world")
        if mjw_model.eq_data.dtype._length_ != EQ_DATA_LENGTH:
            raise RuntimeError(f"gripper.stiction: MuJoCo-Warp's eq_data rows hold {mjw_model.eq_data.dtype._length_} floats, not {EQ_DATA_LENGTH}")
        harden_weld(mjw_model, self.weld, sim.cfg.physics_dt)

        pads = sim.pad_shapes()
        shape_body = model.shape_body.numpy()
        pad_finger = np.full(model.shape_count, -1, dtype=np.int32)
        for local in pads:
            for finger, body in enumerate(lay.gripper.fingers):
                on = shape_body[scene.shape_index(local)] == scene.body_index(body)
                pad_finger[scene.shape_index(local)[on]] = finger
        if not all(np.any(pad_finger == f) for f in (0, 1)):
            raise RuntimeError("gripper.stiction: found no pad on one of the fingers")
        is_nut = np.zeros(model.shape_count, dtype=np.int32)
        is_nut[scene.shape_index(lay.nut_shape)] = 1
        # Each world's MuJoCo geoms of its pads and nut, whose friction the weld replaces.
        geoms = [np.flatnonzero(row) for row in sim.pad_and_nut_geoms()]
        if len({len(g) for g in geoms}) != 1:
            raise RuntimeError("gripper.stiction: worlds differ in their pad and nut geoms")
        geoms = np.stack(geoms).astype(np.int32)
        friction = mjw_model.geom_friction.numpy()
        with wp.ScopedDevice(sim.device):
            self.pad_finger = wp.array(pad_finger, dtype=wp.int32)
            self.is_nut = wp.array(is_nut, dtype=wp.int32)
            self.geoms = wp.array(geoms, dtype=wp.int32)
            self.free_friction = wp.array(np.take_along_axis(friction, geoms[:, :, None], axis=1), dtype=wp.vec3)
            self.housing_body = wp.array(scene.body_index(lay.gripper.housing), dtype=wp.int32)
            self.touches = wp.zeros((worlds, 2), dtype=wp.int32)
            self.held = wp.zeros(worlds, dtype=wp.int32)
            """1 where the world's nut is welded to its gripper, per world, int32."""
            self.taken_opening = wp.zeros(worlds, dtype=float)
            """Each world's finger opening (both fingers' coordinates) when its weld took the nut [m]."""
            self.finger_coords = wp.array(sim.finger_coords(), dtype=wp.int32)
            self.finger_dofs = wp.array(sim.finger_dofs(), dtype=wp.int32)
            self._no_reset = wp.zeros(worlds, dtype=wp.int32)
        self.min_gap = BETWEEN_PADS * sim.cfg.nut_bolt.nut_across_flats
        self._sim = sim

    def update(self, state) -> None:
        """Take or let go of each world's nut by the contacts just found (before the solver step)."""
        sim, c = self._sim, self._sim.contacts
        model = sim.model
        wp.launch(
            count_pad_touches_kernel,
            dim=c.rigid_contact_max,
            inputs=[
                c.rigid_contact_count, c.rigid_contact_shape0, c.rigid_contact_shape1, c.rigid_contact_point0, c.rigid_contact_point1,
                c.rigid_contact_normal, c.rigid_contact_margin0, c.rigid_contact_margin1, model.shape_body, model.shape_world, state.body_q,
                self.pad_finger, self.is_nut,
            ],
            outputs=[self.touches],
        )  # fmt: skip
        self._switch(state, self._no_reset, 0)

    def after_reset(self, reset: wp.array, state) -> None:
        """Let go in the worlds flagged in `reset` (int32, worlds): their start is new."""
        self._switch(state, reset, 1)

    def _switch(self, state, reset: wp.array, use_reset: int) -> None:
        sim = self._sim
        m, d = sim.solver.mjw_model, sim.solver.mjw_data
        wp.launch(
            stick_or_release_kernel,
            dim=sim.cfg.worlds,
            inputs=[
                self.touches, reset, use_reset, self.housing_body, sim.indices.nut_body, state.body_q, self.finger_coords, self.finger_dofs,
                state.joint_q, state.joint_qd, sim.control.joint_target_q, self.min_gap, self.weld, self.geoms, self.free_friction,
            ],
            outputs=[self.held, self.taken_opening, m.eq_data, d.eq_active, m.geom_friction],
        )  # fmt: skip
