"""An external torque on each world's nut about its bolt's axis: what tests and benchmarks turn
the nut with, instead of the gripper."""

from __future__ import annotations

import warp as wp


@wp.kernel
def nut_torque_kernel(
    nut_body: wp.array[wp.int32],
    torque: wp.array[float],
    spin_limit: wp.array[float],
    body_qd: wp.array[wp.spatial_vector],
    spin_inertia: float,
    dt: float,
    # outputs
    body_f: wp.array[wp.spatial_vector],
):
    """Set the external wrench on each world's nut to a torque about +z [N m], cut so that alone
    it would not turn the nut faster than `spin_limit` [rad/s] within one step of `dt`.

    A torque above the thread's friction on a nut of a few grams spins it up by hundreds of rad/s
    per step; the limit keeps a driven nut at a speed a per-step reading of its turns can follow.
    An infinite limit leaves the torque as given.
    """
    w = wp.tid()
    b = nut_body[w]
    tau = torque[w]
    spin = wp.spatial_bottom(body_qd[b])[2]
    room = spin_inertia * (spin_limit[w] - wp.sign(tau) * spin) / dt  # torque that reaches the limit in one step
    tau = wp.sign(tau) * wp.min(wp.abs(tau), wp.max(room, 0.0))
    body_f[b] = wp.spatial_vector(wp.vec3(0.0), wp.vec3(0.0, 0.0, tau))
