"""The jerk-limited command profile on the device (robot.command_profile = "jerk-limited").

Each physics step, each arm joint's and finger's PD target moves toward the policy's command
within bounds on speed, acceleration and jerk; the law and why it plans with BRAKE are in
warp_nutbolt/sim/jerk_limited.py, the float64 NumPy version export-trajectory writes.
"""

from __future__ import annotations

import warp as wp

BRAKE = wp.constant(0.5)
"""warp_nutbolt.sim.jerk_limited.BRAKE (a test holds them equal)."""
CLOSING_STEPS = wp.constant(3)
"""warp_nutbolt.sim.jerk_limited.CLOSING_STEPS."""


f64 = wp.float64


@wp.struct
class ProfileSpec:
    dt: wp.float64
    """Physics step [s]."""
    arm: wp.vec3d
    """Arm joints' speed [rad/s], acceleration [rad/s^2] and jerk [rad/s^3] bounds."""
    finger: wp.vec3d
    """Each finger's speed [m/s], acceleration [m/s^2] and jerk [m/s^3] bounds."""
    stroke: wp.float64
    """Finger travel [m]: a finger's target stops at rest at 0 and at `stroke`, as at the Hand-E's
    end stops."""


@wp.func
def stop_speed(distance: wp.float64, acceleration: wp.float64, jerk: wp.float64) -> wp.float64:
    a, j = acceleration, jerk
    if distance <= a * a * a / (j * j):
        return wp.pow(distance * distance * j, f64(1.0) / f64(3.0))
    return -a * a / (f64(2.0) * j) + wp.sqrt(a * a * a * a / (f64(4.0) * j * j) + f64(2.0) * distance * a)


@wp.func
def step_profile(state: wp.vec3d, command: wp.float64, bounds: wp.vec3d, dt: wp.float64) -> wp.vec3d:
    """(q, v, a) one physics step later; bounds = (speed, acceleration, jerk). In float64, as the
    NumPy version: the exported file is then these targets to float32 rounding."""
    q, v, a = state[0], state[1], state[2]
    vmax, amax, jmax = bounds[0], bounds[1], bounds[2]
    brake = f64(BRAKE)
    cap = vmax - jmax * dt * dt
    close = f64(CLOSING_STEPS) * dt
    e = command - q
    v_want = wp.sign(e) * wp.min(wp.min(cap, stop_speed(wp.abs(e), brake * amax, brake * jmax)), wp.abs(e) / close)
    dv = v_want - v
    a_want = wp.sign(dv) * wp.min(wp.min(amax, wp.sqrt(f64(2.0) * brake * jmax * wp.abs(dv))), wp.abs(dv) / close)
    j = wp.clamp((a_want - a) / dt, -jmax, jmax)
    return wp.vec3d(
        q + v * dt + a * dt * dt / f64(2.0) + j * dt * dt * dt / f64(6.0), v + a * dt + j * dt * dt / f64(2.0), a + j * dt
    )


@wp.kernel
def track_profile_kernel(
    spec: ProfileSpec,
    command: wp.array2d[float],
    arm_coords: wp.array2d[wp.int32],
    finger_coords: wp.array2d[wp.int32],
    # outputs
    profile: wp.array2d[wp.vec3d],
    joint_target_q: wp.array[float],
):
    """Advance world w's seven profiles (six joints, the finger opening) one physics step and
    make them its PD targets."""
    w = wp.tid()
    for j in range(6):
        s = step_profile(profile[w, j], f64(command[w, j]), spec.arm, spec.dt)
        profile[w, j] = s
        joint_target_q[arm_coords[w, j]] = float(s[0])
    f = step_profile(profile[w, 6], f64(command[w, 6]), spec.finger, spec.dt)
    if f[0] < f64(0.0) or f[0] > spec.stroke:
        f = wp.vec3d(wp.clamp(f[0], f64(0.0), spec.stroke), f64(0.0), f64(0.0))
    profile[w, 6] = f
    joint_target_q[finger_coords[w, 0]] = float(f[0])
    joint_target_q[finger_coords[w, 1]] = float(f[0])


@wp.kernel
def rest_profile_kernel(
    reset: wp.array[wp.int32],
    command: wp.array2d[float],
    # outputs
    profile: wp.array2d[wp.vec3d],
):
    """A world reset now starts at rest at its command (the PD target the reset set)."""
    w = wp.tid()
    if reset[w] != 0:
        for c in range(7):
            profile[w, c] = wp.vec3d(f64(command[w, c]), f64(0.0), f64(0.0))
