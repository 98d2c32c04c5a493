"""Count a nut's turns from its own yaw, one sample per step (independent of any thread model)."""

from __future__ import annotations

import math

import numpy as np


def nut_yaw(pose: np.ndarray) -> np.ndarray:
    """Yaw about +z [rad] of poses (position + xyzw quaternion), shape (worlds, 7) -> (worlds,)."""
    return 2 * np.arctan2(pose[:, 5], pose[:, 6])


class TurnCounter:
    """Unwrapped turns about +z since the first pose; samples must be under half a turn apart."""

    def __init__(self, pose: np.ndarray):
        self._yaw = nut_yaw(pose)
        self.turns = np.zeros(len(pose))
        """Turns per world [-], positive counter-clockwise seen from above."""

    def update(self, pose: np.ndarray) -> np.ndarray:
        yaw = nut_yaw(pose)
        self.turns += ((yaw - self._yaw + math.pi) % (2 * math.pi) - math.pi) / (2 * math.pi)
        self._yaw = yaw
        return self.turns
