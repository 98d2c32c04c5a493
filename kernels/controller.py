"""The policy-step controller: action -> differential IK -> clipped joint command -> min-jerk blend.

`dls_command_kernel` runs once per policy step. It turns the TCP twist asked for by the action
into joint increments by damped least squares on Newton's articulation Jacobian, adds them to the
previous command (not the measured joints, so a zero action holds the arm instead of letting it
creep down by its gravity sag each step), scales the change down uniformly until no joint exceeds
its speed limit (so the TCP keeps its direction), and clips the result to the joint range; the finger command is clipped to the Hand-E's speed and stroke.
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
    actions: wp.array2d[float],
    lower: wp.array[float],
    upper: wp.array[float],
    # outputs
    command: wp.array2d[float],
    command_start: wp.array2d[float],
    applied_action: wp.array2d[float],
):
    """command (worlds, 7) holds the last command on entry and the new one on exit."""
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
    dq = wp.transpose(jm) @ solve_spd6(jjt, twist)

    # Scale the whole increment, not each joint alone: the TCP keeps the direction asked for.
    largest = float(0.0)
    for j in range(6):
        largest = wp.max(largest, wp.abs(dq[j]))
    scale = float(1.0)
    if largest > spec.arm_step:
        scale = spec.arm_step / largest
    for j in range(6):
        last = command[w, j]
        command_start[w, j] = last
        command[w, j] = wp.clamp(last + scale * dq[j], lower[j], upper[j])
    last_f = command[w, 6]
    command_start[w, 6] = last_f
    want = 0.5 * (grip + 1.0) * spec.stroke
    command[w, 6] = wp.clamp(last_f + wp.clamp(want - last_f, -spec.finger_step, spec.finger_step), 0.0, spec.stroke)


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
