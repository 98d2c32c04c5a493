"""Motion limits for exported trajectories, deliberately below what a UR5e can do.

Sources: the UR5e data sheet gives 180 deg/s (3.14 rad/s) for every joint; URScript's own
`movej` defaults are 1.05 rad/s and 1.4 rad/s^2; Universal Robots recommend servoJ at the
controller rate (500 Hz e-Series). Our defaults: 1.0 rad/s (under a third of the data-sheet
speed, and exactly the paper's kind of clipping at 0.05 rad per 20 Hz step), 4 rad/s^2 and
40 rad/s^3; the gripper column (total Hand-E opening, 0-50 mm, 0.15 m/s per finger) is limited
to 0.3 m/s, 2 m/s^2 and 20 m/s^3. Every field can be overridden on the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class MotionLimits:
    velocity: float = 1.0
    """Joint speed bound [rad/s]."""
    acceleration: float = 4.0
    """Joint acceleration bound [rad/s^2]."""
    jerk: float = 40.0
    """Joint jerk bound [rad/s^3]."""
    clip_per_step: float = 0.05
    """Largest joint change between consecutive 20 Hz targets [rad]; larger changes are clipped."""
    gripper_velocity: float = 0.3
    gripper_acceleration: float = 2.0
    gripper_jerk: float = 20.0
    gripper_max: float = 0.05
    """Hand-E total opening [m]."""
    joint_lower: tuple[float, ...] = (-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi)
    joint_upper: tuple[float, ...] = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)

    def per_dof(self) -> tuple[list[float], list[float], list[float]]:
        """(velocity, acceleration, jerk) bounds for six joints and the gripper."""
        return (
            [self.velocity] * 6 + [self.gripper_velocity],
            [self.acceleration] * 6 + [self.gripper_acceleration],
            [self.jerk] * 6 + [self.gripper_jerk],
        )
