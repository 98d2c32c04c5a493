"""Motion limits for exported trajectories, deliberately below what a UR5e can do.

Sources: the UR5e data sheet gives 180 deg/s (3.14 rad/s) for every joint; URScript's own
`movej` defaults are 1.05 rad/s and 1.4 rad/s^2; Universal Robots recommend servoJ at the
controller rate (500 Hz e-Series). Our defaults: 1.0 rad/s (under a third of the data-sheet
speed, and exactly the paper's kind of clipping at 0.05 rad per 20 Hz step), 4 rad/s^2 and
40 rad/s^3. The gripper column (total Hand-E opening, 0-50 mm, 0.15 m/s per finger) is planned
with the arm at 0.3 m/s, 2 m/s^2 and 20 m/s^3, so that it keeps time with it; it is a position
command to a device that runs its own motion profile (through its URCap, not servoJ), so the
check holds it to its range and speed only.

`UR5E` is the hard ceiling: what the arm itself allows. Speed and ranges are the data sheet's;
UR publish no joint acceleration or jerk bound (only torques), so ours are the 10 rad/s^2 UR's
own MoveIt configuration uses and the jerk at which that acceleration is reached within one
20 Hz step (200 rad/s^3). The command line may loosen our defaults up to `UR5E`, and a
trajectory's JSON sidecar may only tighten them: `bounded` applies the ceiling to whatever a
file says, so an edited sidecar cannot let a trajectory through that the arm should not run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from warp_nutbolt.config.sim import UR5eParams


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
    joint_lower: tuple[float, ...] = UR5eParams.joint_lower
    """Joint ranges [rad]: the simulated arm's (config.UR5eParams), the data sheet's."""
    joint_upper: tuple[float, ...] = UR5eParams.joint_upper

    def per_dof(self) -> tuple[list[float], list[float], list[float]]:
        """(velocity, acceleration, jerk) bounds for six joints and the gripper."""
        return (
            [self.velocity] * 6 + [self.gripper_velocity],
            [self.acceleration] * 6 + [self.gripper_acceleration],
            [self.jerk] * 6 + [self.gripper_jerk],
        )


UR5E = MotionLimits(
    velocity=math.pi,
    acceleration=10.0,
    jerk=200.0,
    clip_per_step=math.pi * 0.05,  # the data-sheet speed for one 20 Hz step
    gripper_velocity=0.3,  # Hand-E: 0.15 m/s per finger
    gripper_acceleration=4.0,
    gripper_jerk=40.0,
)
"""The UR5e with a Hand-E at its own limits (module docstring): nothing exported, checked or
played may exceed these."""

UPPER_BOUNDS = tuple(f.name for f in dataclasses.fields(MotionLimits) if f.name != "joint_lower")


def over_ceiling(limits: MotionLimits, ceiling: MotionLimits = UR5E) -> list[str]:
    """The fields of `limits` looser than `ceiling`, as `name value > bound` strings."""
    over = []
    for name in UPPER_BOUNDS:
        value, bound = getattr(limits, name), getattr(ceiling, name)
        if isinstance(value, tuple):
            over += [f"{name}[{j}] {v:g} > {b:g}" for j, (v, b) in enumerate(zip(value, bound)) if v > b]
        elif value > bound:
            over.append(f"{name} {value:g} > {bound:g}")
    over += [f"joint_lower[{j}] {v:g} < {b:g}" for j, (v, b) in enumerate(zip(limits.joint_lower, ceiling.joint_lower)) if v < b]
    return over


def bounded(limits: MotionLimits, ceiling: MotionLimits = UR5E) -> MotionLimits:
    """`limits` with every field held within `ceiling` (a looser value becomes the ceiling's)."""
    fields = {}
    for name in UPPER_BOUNDS:
        value, bound = getattr(limits, name), getattr(ceiling, name)
        fields[name] = tuple(map(min, value, bound)) if isinstance(value, tuple) else min(value, bound)
    fields["joint_lower"] = tuple(map(max, limits.joint_lower, ceiling.joint_lower))
    return MotionLimits(**fields)


def add_motion_limit_arguments(parser) -> None:
    """--velocity, --acceleration, --jerk and --clip-per-step, defaulting to MotionLimits()."""
    defaults = MotionLimits()
    for name, default, unit in (
        ("velocity", defaults.velocity, "rad/s"),
        ("acceleration", defaults.acceleration, "rad/s^2"),
        ("jerk", defaults.jerk, "rad/s^3"),
        ("clip-per-step", defaults.clip_per_step, "rad per 20 Hz step"),
    ):
        parser.add_argument(f"--{name}", type=float, default=default, help=f"joint bound [{unit}] (default {default:g})")


def motion_limits_from_arguments(args) -> MotionLimits:
    return MotionLimits(velocity=args.velocity, acceleration=args.acceleration, jerk=args.jerk, clip_per_step=args.clip_per_step)
