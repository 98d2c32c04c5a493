"""Table I distances in NumPy, from recorded poses (the env computes the same on device)."""

from __future__ import annotations

import numpy as np


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by xyzw quaternions q [..., 4]."""
    u, w = q[..., :3], q[..., 3:4]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def tcp_position(housing_pose: np.ndarray, tcp_offset: float) -> np.ndarray:
    """Tool centre point [..., 3] from gripper-housing poses [..., 7] (TCP on the housing's +z)."""
    offset = np.broadcast_to(np.array([0.0, 0.0, tcp_offset]), housing_pose[..., :3].shape)
    return housing_pose[..., :3] + rotate(housing_pose[..., 3:], offset)


def table_distances(nut: np.ndarray, tcp: np.ndarray, target: np.ndarray, band: float) -> np.ndarray:
    """[K, F, 4]: fingertip-midpoint-nut xy and z distance, nut-target distance, and the separated
    flag (1 from the first frame the nut is within `band` of C in z), from positions [K, F, 3]."""
    d = tcp - nut
    ac = np.asarray(target) - nut
    separated = np.maximum.accumulate((np.abs(ac[..., 2]) < band).astype(np.float64), axis=-1)
    return np.stack([np.hypot(d[..., 0], d[..., 1]), np.abs(d[..., 2]), np.linalg.norm(ac, axis=-1), separated], axis=-1)
