"""The identified parameters and the space the optimisers search.

Groups as in the paper: `stiffness` (PD stiffness K of joints 1-3 and 4-6), `friction` (joint
friction F, same groups) and `masses` (links 1-6 and the gripper). Each parameter is searched as
log(value / nominal) within [-log(range), log(range)], so a factor of 2 up or down costs the same.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from warp_nutbolt.config.sim import ConfigError, HandEParams, UR5eParams

GROUPS = {
    "stiffness": ("stiffness_j1-3", "stiffness_j4-6"),
    "friction": ("friction_j1-3", "friction_j4-6"),
    "masses": ("mass_link1", "mass_link2", "mass_link3", "mass_link4", "mass_link5", "mass_link6", "mass_gripper"),
}


def nominal_values(robot: UR5eParams, gripper: HandEParams) -> dict:
    return {
        "stiffness_j1-3": robot.stiffness[0],
        "stiffness_j4-6": robot.stiffness[1],
        "friction_j1-3": robot.friction[0],
        "friction_j4-6": robot.friction[1],
        **{f"mass_link{i + 1}": m for i, m in enumerate(robot.link_masses)},
        "mass_gripper": gripper.mass,
    }


class ParamSpace:
    def __init__(self, groups: list[str], robot: UR5eParams = UR5eParams(), gripper: HandEParams = HandEParams(), factor_range: float = 3.0):
        unknown = [g for g in groups if g not in GROUPS]
        if unknown or not groups:
            raise ConfigError(f"--params {','.join(groups)}: allowed groups are {', '.join(GROUPS)} (comma separated)")
        self.groups = groups
        self.names = [n for g in groups for n in GROUPS[g]]
        self.nominal_all = nominal_values(robot, gripper)
        self.nominal = np.array([self.nominal_all[n] for n in self.names])
        self.bound = math.log(factor_range)
        self.robot, self.gripper = robot, gripper

    @property
    def dim(self) -> int:
        return len(self.names)

    def values(self, x: np.ndarray) -> np.ndarray:
        """Physical values [..., D] from search coordinates x [..., D]."""
        return self.nominal * np.exp(np.clip(x, -self.bound, self.bound))

    def coords(self, values: np.ndarray) -> np.ndarray:
        return np.log(np.asarray(values) / self.nominal)

    def full(self, x: np.ndarray) -> dict:
        """Every parameter (searched or nominal) by name, for one point x [D]."""
        out = dict(self.nominal_all)
        out.update(dict(zip(self.names, self.values(x).tolist())))
        return out

    def robot_params(self, x: np.ndarray) -> tuple[UR5eParams, HandEParams]:
        """The simulator's parameter dataclasses at x: what `sysid` writes as JSON."""
        v = self.full(x)
        robot = dataclasses.replace(
            self.robot,
            stiffness=(v["stiffness_j1-3"], v["stiffness_j4-6"]),
            friction=(v["friction_j1-3"], v["friction_j4-6"]),
            link_masses=tuple(v[f"mass_link{i + 1}"] for i in range(6)),
        )
        return robot, dataclasses.replace(self.gripper, mass=v["mass_gripper"])
