"""An external torque on each world's nut about its bolt's axis: what tests and benchmarks turn
the nut with, instead of the gripper."""

from __future__ import annotations

import warp as wp


@wp.kernel
def nut_torque_kernel(
    nut_body: wp.array[wp.int32],
    torque: wp.array[float],
    # outputs
    body_f: wp.array[wp.spatial_vector],
):
    """Set the external wrench on each world's nut to a torque about +z [N m]."""
    w = wp.tid()
    body_f[nut_body[w]] = wp.spatial_vector(wp.vec3(0.0), wp.vec3(0.0, 0.0, torque[w]))
