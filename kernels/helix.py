"""The helix thread model: an engaged nut keeps to the bolt's helix; above the thread it flies free.

Runs after every physics step, one thread per world. While engaged, the nut has one degree of
freedom, its thread angle theta [rad]: centre at height z0 + k theta on the bolt axis and yaw
yaw0 + theta, with lead k = pitch / (2 pi) (negative for a left-hand thread). The solver has just
integrated the nut as a free body under gravity, finger contacts and applied wrenches; we keep the
part of that motion which the thread allows: the spin s = w . z_bolt, and theta advances by s dt.
An M16 x 2 thread is self-locking (lead angle 2.3 deg, below a steel friction angle of 6-9 deg),
so axial forces, gravity included, never turn the nut: its axial velocity is slaved, v_z = k s. The nut is released when its centre rises past the separation
height, and re-threads when a free nut comes down onto the top of the thread, near the axis and
upright. Off the axis a free nut passes the bolt: nut-bolt contact belongs to this model, and it
models only the thread.

Thread friction must act inside the solver's constraint solve, where the fingers push against it;
applied afterwards it would only brake the 33 g nut. So while a world's nut is engaged this kernel
sets the solver's per-world friction loss (Coulomb torque T) and damping (viscous c) of the nut's
spin DOF; both are zero while it is free.
"""

from __future__ import annotations

import warp as wp


@wp.struct
class HelixSpec:
    """Thread geometry and friction, shared by all worlds (SI units)."""

    lead: float
    """Rise per radian k = pitch / (2 pi) [m/rad], signed by hand."""
    start_height: float
    """Nut-centre height above the bolt base at theta = 0 [m]."""
    start_yaw: float
    """Nut yaw at theta = 0 [rad]."""
    separation_height: float
    """Nut-centre height at which the thread lets go [m]."""
    seat_height: float
    """Lowest nut-centre height: the nut sits on the bolt head [m]."""
    friction_torque: float
    """Coulomb thread friction T [N m]."""
    viscous: float
    """Viscous thread friction c [N m s/rad]."""
    engage_radius: float
    """A free nut re-threads within this distance of the axis [m] ..."""
    engage_cos_tilt: float
    """... with cos(tilt) above this [-]."""


@wp.func
def yaw_about_z(q: wp.quat) -> float:
    """Twist angle of rotation q about +z (swing-twist decomposition) [rad]."""
    return 2.0 * wp.atan2(q[2], q[3])


@wp.func
def wrap_angle(a: float) -> float:
    return a - 6.283185307179586 * wp.round(a / 6.283185307179586)


@wp.func
def thread_angle_for(spec: HelixSpec, height: float, yaw: float) -> float:
    """The thread angle whose yaw matches `yaw` and whose height is nearest `height` [rad]."""
    base = wrap_angle(yaw - spec.start_yaw)
    turns_off = ((height - spec.start_height) / spec.lead - base) / 6.283185307179586
    return base + 6.283185307179586 * wp.round(turns_off)


@wp.func
def helix_height(spec: HelixSpec, theta: float) -> float:
    """Nut-centre height above the bolt base at thread angle theta, on the thread [m]."""
    return spec.start_height + spec.lead * theta


@wp.func
def nut_pose_on_axis(spec: HelixSpec, origin: wp.vec3, height: float, theta: float) -> wp.transform:
    """The nut upright on the bolt axis with its centre `height` above the base `origin` and the
    yaw of thread angle theta: on the thread where height = helix_height(theta), and the pose a
    nut keeps when it leaves the thread (its angle stops at release)."""
    return wp.transform(origin + wp.vec3(0.0, 0.0, height), wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), spec.start_yaw + theta))


@wp.func
def write_free_joint_pose(pose: wp.transform, c: int, joint_q: wp.array[float]):
    """A free joint's coordinates from c on: COM position, then the xyzw quaternion (the nut's
    COM is its frame origin)."""
    p = wp.transform_get_translation(pose)
    q = wp.transform_get_rotation(pose)
    for i in range(3):
        joint_q[c + i] = p[i]
    for i in range(4):
        joint_q[c + 3 + i] = q[i]


@wp.func
def set_thread_friction(
    spec: HelixSpec,
    on: float,
    w: int,
    spin: int,
    dof_frictionloss: wp.array2d[float],
    dof_damping: wp.array2d[float],
):
    """Switch the solver's thread friction for world w's nut on (on = 1) or off (on = 0)."""
    dof_frictionloss[w, spin] = on * spec.friction_torque
    dof_damping[w, spin] = on * spec.viscous


@wp.kernel
def helix_thread_kernel(
    spec: HelixSpec,
    dt: float,
    nut_body: wp.array[wp.int32],
    nut_coord: wp.array[wp.int32],
    nut_dof: wp.array[wp.int32],
    bolt_position: wp.array[wp.vec3],
    enabled: wp.array[wp.int32],
    spin_dof: wp.array[wp.int32],
    # outputs
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    engaged: wp.array[wp.int32],
    thread_angle: wp.array[float],
    dof_frictionloss: wp.array2d[float],
    dof_damping: wp.array2d[float],
):
    w = wp.tid()
    if enabled[w] == 0:
        return
    b = nut_body[w]
    pose = body_q[b]
    origin = bolt_position[w]
    local = wp.transform_get_translation(pose) - origin
    rot = wp.transform_get_rotation(pose)
    om = wp.spatial_bottom(body_qd[b])

    theta = thread_angle[w]
    if engaged[w] == 0:
        axis = wp.quat_rotate(rot, wp.vec3(0.0, 0.0, 1.0))
        radial = wp.sqrt(local[0] * local[0] + local[1] * local[1])
        if local[2] < spec.separation_height and radial < spec.engage_radius and axis[2] > spec.engage_cos_tilt:
            # The bolt is solid: a nut that came down on the axis is caught by the thread's top
            # turn, however far it fell within this step.
            catch = wp.min(local[2], spec.separation_height - 1.0e-4)
            theta = thread_angle_for(spec, catch, yaw_about_z(rot))
            # A nut whose turn puts it at or past the thread's end has not met the thread yet: it
            # stays free (a nut let go there falls until its turn meets the thread a pitch lower).
            # Catching it a turn lower at once dropped a nut just released in the fingers by 2 mm.
            if helix_height(spec, theta) < spec.separation_height:
                engaged[w] = 1
        if engaged[w] == 0:
            set_thread_friction(spec, 0.0, w, spin_dof[w], dof_frictionloss, dof_damping)
            return

    s = om[2]
    theta = theta + s * dt
    height = helix_height(spec, theta)
    if height < spec.seat_height:
        # Seated on the head: the nut cannot screw further down.
        theta = (spec.seat_height - spec.start_height) / spec.lead
        height = spec.seat_height
        s = 0.0
    thread_angle[w] = theta
    on_thread = 1.0
    if height >= spec.separation_height:
        engaged[w] = 0  # free from here on; the solver carries its last screw velocity
        on_thread = 0.0
    set_thread_friction(spec, on_thread, w, spin_dof[w], dof_frictionloss, dof_damping)

    pose_on_thread = nut_pose_on_axis(spec, origin, height, theta)
    lin = wp.vec3(0.0, 0.0, spec.lead * s)
    ang = wp.vec3(0.0, 0.0, s)
    body_q[b] = pose_on_thread
    body_qd[b] = wp.spatial_vector(lin, ang)
    # The solver reads the free joint's coordinates and velocities (COM velocity, world angular
    # velocity) too.
    write_free_joint_pose(pose_on_thread, nut_coord[w], joint_q)
    d = nut_dof[w]
    joint_qd[d + 0] = lin[0]
    joint_qd[d + 1] = lin[1]
    joint_qd[d + 2] = lin[2]
    joint_qd[d + 3] = ang[0]
    joint_qd[d + 4] = ang[1]
    joint_qd[d + 5] = ang[2]


@wp.kernel
def helix_reset_friction_kernel(
    spec: HelixSpec,
    reset: wp.array[wp.int32],
    enabled: wp.array[wp.int32],
    engaged: wp.array[wp.int32],
    spin_dof: wp.array[wp.int32],
    # outputs
    dof_frictionloss: wp.array2d[float],
    dof_damping: wp.array2d[float],
):
    """After a masked reset placed each reset world's nut (and set `engaged`): its thread friction
    on where the nut starts on the thread, off where it starts free."""
    w = wp.tid()
    if reset[w] != 0 and enabled[w] != 0:
        set_thread_friction(spec, float(engaged[w]), w, spin_dof[w], dof_frictionloss, dof_damping)


@wp.kernel
def place_nut_kernel(
    spec: HelixSpec,
    theta: float,
    nut_coord: wp.array[wp.int32],
    bolt_position: wp.array[wp.vec3],
    # outputs
    joint_q: wp.array[float],
    thread_angle: wp.array[float],
):
    """Every world's nut on its thread at angle theta (a replay's start), before forward kinematics."""
    w = wp.tid()
    write_free_joint_pose(nut_pose_on_axis(spec, bolt_position[w], helix_height(spec, theta), theta), nut_coord[w], joint_q)
    thread_angle[w] = theta
