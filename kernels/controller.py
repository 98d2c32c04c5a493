"""The policy-step controller: action -> differential IK -> clipped joint command -> min-jerk blend.

`dls_command_kernel` runs once per policy step. It turns the TCP twist asked for by the action
into joint increments by damped least squares on Newton's articulation Jacobian, adds them to the
previous command (not the measured joints, so a zero action holds the arm instead of letting it
creep down by its gravity sag each step), scales the change down uniformly until no joint exceeds
its speed limit (so the TCP keeps its direction), and clips the result to the joint range; the finger command is clipped to the Hand-E's speed and stroke.

With `hold_pose` the twist solved for is not the action's alone but the way from the commanded
pose to a TCP pose target kept per world, plus the action's, which also moves the target. A first-order IK step misses a
little of every motion (a rotation about the TCP displaces it by a second-order amount of one
sign), so increments alone drift the TCP over many steps; solving for the target each step
corrects what the last one missed. The way is measured from the commanded pose (the forward
kinematics of the command, `command_pose_kernel` and Newton's `eval_fk`), not the measured one,
so a pad or thread that holds the arm back is not integrated into the command. The speed clip scales the action's share, never the way to the target, and the target
moves only by the share taken, so nothing winds up behind the clip; its lead over the commanded
pose is bounded, so nothing winds up behind a joint limit either.
`blend_targets_kernel` then spreads the change over the physics substeps along the minimum-jerk
profile 10 s^3 - 15 s^4 + 6 s^5, which the solver's PD drives track.
"""

from __future__ import annotations

import warp as wp

ARM_JOINTS = 6
COMMANDS = ARM_JOINTS + 1
"""Per-world command: six arm joints [rad] and one finger opening [m]."""

mat66 = wp.types.matrix(shape=(6, 6), dtype=float)
vec6 = wp.types.vector(length=6, dtype=float)


@wp.struct
class ControllerSpec:
    position_scale: float
    rotation_scale: float
    damping: float
    arm_step: float
    """Largest arm joint change per policy step [rad]: speed limit x policy dt."""
    finger_step: float
    """Largest finger change per policy step [m]."""
    stroke: float
    tcp_offset: wp.vec3
    """Tool centre point in the gripper housing's frame [m]."""
    link_row: int
    """First Jacobian row of the housing link in its articulation."""
    hold_pose: int
    """1: solve for a TCP pose target kept per world (see the module docstring); 0: the action's twist alone."""


@wp.func
def solve_spd6(a: mat66, b: vec6) -> vec6:
    """x with a x = b for symmetric positive definite a (Cholesky)."""
    l = mat66()
    for j in range(6):
        s = a[j, j]
        for k in range(j):
            s -= l[j, k] * l[j, k]
        d = wp.sqrt(wp.max(s, 1.0e-12))
        l[j, j] = d
        for i in range(j + 1, 6):
            t = a[i, j]
            for k in range(j):
                t -= l[i, k] * l[j, k]
            l[i, j] = t / d
    y = vec6()
    for i in range(6):
        t = b[i]
        for k in range(i):
            t -= l[i, k] * y[k]
        y[i] = t / l[i, i]
    x = vec6()
    for ii in range(6):
        i = 5 - ii
        t = y[i]
        for k in range(i + 1, 6):
            t -= l[k, i] * x[k]
        x[i] = t / l[i, i]
    return x


@wp.func
def finite_action(v: float) -> float:
    """Clamp to [-1, 1]; a non-finite action component counts as 0."""
    if wp.isfinite(v):
        return wp.clamp(v, -1.0, 1.0)
    return 0.0


@wp.func
def quat_from_rotation_vector(v: wp.vec3) -> wp.quat:
    angle = wp.length(v)
    if angle < 1.0e-9:
        return wp.normalize(wp.quat(0.5 * v[0], 0.5 * v[1], 0.5 * v[2], 1.0))
    return wp.quat_from_axis_angle(v / angle, angle)


@wp.func
def rotation_vector(q: wp.quat) -> wp.vec3:
    """Axis x angle of the unit quaternion q, angle in [0, pi]."""
    if q[3] < 0.0:
        q = -q
    v = wp.vec3(q[0], q[1], q[2])
    s = wp.length(v)
    if s < 1.0e-9:
        return 2.0 * v
    return v * (2.0 * wp.atan2(s, q[3]) / s)


@wp.func
def clamp_length(v: wp.vec3, longest: float) -> wp.vec3:
    n = wp.length(v)
    if n > longest:
        return v * (longest / n)
    return v


@wp.func
def tcp_jacobian(
    spec: ControllerSpec,
    jac: wp.array3d[float],
    art: int,
    arm_columns: wp.array[wp.int32],
    tcp_minus_com: wp.vec3,
) -> mat66:
    """6 x 6 Jacobian of the TCP's (linear, angular) world velocity w.r.t. the arm joint speeds.

    Newton's rows give the housing's COM velocity v and angular velocity w; the TCP moves with
    v + w x r, r = TCP - COM.
    """
    m = mat66()
    r0 = spec.link_row
    for c in range(6):
        col = arm_columns[c]
        v = wp.vec3(jac[art, r0 + 0, col], jac[art, r0 + 1, col], jac[art, r0 + 2, col])
        om = wp.vec3(jac[art, r0 + 3, col], jac[art, r0 + 4, col], jac[art, r0 + 5, col])
        lin = v + wp.cross(om, tcp_minus_com)
        for i in range(3):
            m[i, c] = lin[i]
            m[i + 3, c] = om[i]
    return m


@wp.kernel
def dls_command_kernel(
    spec: ControllerSpec,
    jac: wp.array3d[float],
    articulation: wp.array[wp.int32],
    arm_columns: wp.array[wp.int32],
    housing: wp.array[wp.int32],
    body_q: wp.array[wp.transform],
    body_com: wp.array[wp.vec3],
    commanded_body_q: wp.array[wp.transform],
    actions: wp.array2d[float],
    lower: wp.array[float],
    upper: wp.array[float],
    # outputs
    command: wp.array2d[float],
    command_start: wp.array2d[float],
    applied_action: wp.array2d[float],
    target_position: wp.array[wp.vec3],
    target_rotation: wp.array[wp.quat],
    target_set: wp.array[wp.int32],
):
    """command (worlds, 7) holds the last command on entry and the new one on exit; the pose
    target (read and written only with `spec.hold_pose`) is re-taken from the commanded pose in
    a world whose `target_set` is 0."""
    w = wp.tid()
    a = vec6()
    for i in range(6):
        a[i] = finite_action(actions[w, i])
    grip = finite_action(actions[w, 6])
    for i in range(6):
        applied_action[w, i] = a[i]
    applied_action[w, 6] = grip

    xf = body_q[housing[w]]
    tcp = wp.transform_point(xf, spec.tcp_offset)
    com = wp.transform_point(xf, body_com[housing[w]])
    jm = tcp_jacobian(spec, jac, articulation[w], arm_columns, tcp - com)

    twist = vec6()
    for i in range(3):
        twist[i] = a[i] * spec.position_scale
        twist[i + 3] = a[i + 3] * spec.rotation_scale
    lam2 = spec.damping * spec.damping
    jjt = jm @ wp.transpose(jm)
    for i in range(6):
        jjt[i, i] = jjt[i, i] + lam2
    dq_action = wp.transpose(jm) @ solve_spd6(jjt, twist)

    # The way still to go from the commanded pose to the target, solved the same way.
    dq_target = vec6()
    commanded_position = wp.vec3()
    commanded_rotation = wp.quat_identity()
    if spec.hold_pose != 0:
        commanded = commanded_body_q[housing[w]]
        commanded_position = wp.transform_point(commanded, spec.tcp_offset)
        commanded_rotation = wp.transform_get_rotation(commanded)
        if target_set[w] == 0:
            target_position[w] = commanded_position
            target_rotation[w] = commanded_rotation
            target_set[w] = 1
        to_position = target_position[w] - commanded_position
        to_rotation = rotation_vector(target_rotation[w] * wp.quat_inverse(commanded_rotation))
        way = vec6(to_position[0], to_position[1], to_position[2], to_rotation[0], to_rotation[1], to_rotation[2])
        dq_target = wp.transpose(jm) @ solve_spd6(jjt, way)

    # dq = dq_target + share * dq_action with the largest share in [0, 1] that keeps every joint
    # within its speed limit: the action is scaled as a whole (the TCP keeps the direction asked
    # for), the way to the target never. If the way alone is too fast, it is scaled and no action taken.
    largest = float(0.0)
    for j in range(6):
        largest = wp.max(largest, wp.abs(dq_target[j]))
    share = float(0.0)
    way_scale = float(1.0)
    if largest > spec.arm_step:
        way_scale = spec.arm_step / largest
    else:
        share = 1.0
        for j in range(6):
            if wp.abs(dq_target[j] + dq_action[j]) > spec.arm_step:
                room = spec.arm_step - wp.sign(dq_action[j]) * dq_target[j]
                share = wp.min(share, room / wp.abs(dq_action[j]))
    for j in range(6):
        last = command[w, j]
        command_start[w, j] = last
        command[w, j] = wp.clamp(last + way_scale * dq_target[j] + share * dq_action[j], lower[j], upper[j])
    if spec.hold_pose != 0:
        # The target moves by the share of the action taken; its lead over the commanded pose stays
        # within two steps' largest twist (each action component at 1), so a joint held at its
        # range cannot wind it up.
        reach = 2.0 * wp.sqrt(3.0)
        position = target_position[w] + share * wp.vec3(twist[0], twist[1], twist[2])
        rotation = wp.normalize(quat_from_rotation_vector(share * wp.vec3(twist[3], twist[4], twist[5])) * target_rotation[w])
        position = commanded_position + clamp_length(position - commanded_position, reach * spec.position_scale)
        lead = rotation_vector(rotation * wp.quat_inverse(commanded_rotation))
        target_position[w] = position
        target_rotation[w] = wp.normalize(quat_from_rotation_vector(clamp_length(lead, reach * spec.rotation_scale)) * commanded_rotation)
    last_f = command[w, 6]
    command_start[w, 6] = last_f
    want = 0.5 * (grip + 1.0) * spec.stroke
    command[w, 6] = wp.clamp(last_f + wp.clamp(want - last_f, -spec.finger_step, spec.finger_step), 0.0, spec.stroke)


@wp.kernel
def command_pose_kernel(
    joint_q: wp.array[float],
    command: wp.array2d[float],
    arm_coords: wp.array2d[wp.int32],
    # outputs
    commanded_joint_q: wp.array[float],
):
    """joint_q with each world's arm coordinates replaced by its last command (one thread per coordinate row)."""
    w = wp.tid()
    for j in range(6):
        commanded_joint_q[arm_coords[w, j]] = command[w, j]


@wp.kernel
def forget_pose_target_kernel(done: wp.array[wp.int32], target_set: wp.array[wp.int32]):
    """Worlds just reset take their next pose target from their new commanded pose."""
    w = wp.tid()
    if done[w] != 0:
        target_set[w] = 0


@wp.func
def min_jerk(s: float) -> float:
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@wp.kernel
def blend_targets_kernel(
    s: float,
    command_start: wp.array2d[float],
    command: wp.array2d[float],
    arm_coords: wp.array2d[wp.int32],
    finger_coords: wp.array2d[wp.int32],
    # outputs
    joint_target_q: wp.array[float],
):
    """PD targets at fraction s of the policy step, on the minimum-jerk path from start to command."""
    w = wp.tid()
    b = min_jerk(s)
    for j in range(6):
        q0 = command_start[w, j]
        joint_target_q[arm_coords[w, j]] = q0 + b * (command[w, j] - q0)
    f0 = command_start[w, 6]
    f = f0 + b * (command[w, 6] - f0)
    joint_target_q[finger_coords[w, 0]] = f
    joint_target_q[finger_coords[w, 1]] = f
