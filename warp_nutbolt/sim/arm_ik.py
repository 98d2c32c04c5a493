"""Inverse kinematics of the tool centre point, through Newton's `newton.ik.IKSolver`.

Works on a one-world model of the arm and gripper alone, in the arm's base frame; batched over
any number of problems (one per world, or one per waypoint).
"""

from __future__ import annotations

import math

import newton
import newton.ik
import numpy as np
import warp as wp

from warp_nutbolt.assets.robot import free_robot_builder
from warp_nutbolt.config.sim import SimConfig


def tool_down_quat(yaw: float) -> np.ndarray:
    """xyzw quaternion of a tool frame whose z points down (-z) and whose x is at `yaw` about +z."""
    half = 0.5 * yaw
    # Rz(yaw) * Rx(pi)
    return np.array([math.cos(half), math.sin(half), 0.0, 0.0])


class ArmIK:
    """Solve joint angles that put the tool centre point at given poses."""

    def __init__(self, cfg: SimConfig, problems: int):
        builder, _, gripper = free_robot_builder(cfg.robot, cfg.gripper)
        self.model = builder.finalize(device="cpu")
        self.problems = problems
        self.coords = self.model.joint_coord_count
        self.target_pos = wp.zeros(problems, dtype=wp.vec3, device="cpu")
        self.target_rot = wp.zeros(problems, dtype=wp.vec4, device="cpu")
        tcp = wp.vec3(0.0, 0.0, cfg.gripper.tcp_offset)
        objectives = [
            newton.ik.IKObjectivePosition(gripper.housing, tcp, self.target_pos),
            newton.ik.IKObjectiveRotation(gripper.housing, wp.quat_identity(), self.target_rot),
            newton.ik.IKObjectiveJointLimit(
                self.model.joint_limit_lower, self.model.joint_limit_upper, weight=0.1
            ),
        ]
        self.solver = newton.ik.IKSolver(self.model, problems, objectives, jacobian_mode="analytic")

    def solve(self, position: np.ndarray, quat_xyzw: np.ndarray, seed: np.ndarray, iterations: int = 60) -> np.ndarray:
        """Arm joint angles [rad], shape (problems, 6), for TCP positions (problems, 3) [m] and
        orientations (problems, 4) in the arm base frame, starting from `seed` (problems, 6)."""
        self.target_pos.assign(np.asarray(position, dtype=np.float32).reshape(self.problems, 3))
        self.target_rot.assign(np.asarray(quat_xyzw, dtype=np.float32).reshape(self.problems, 4))
        q = np.zeros((self.problems, self.coords), dtype=np.float32)
        q[:, :6] = seed
        q_in = wp.array(q, dtype=wp.float32, device="cpu")
        q_out = wp.zeros_like(q_in)
        self.solver.reset()
        self.solver.step(q_in, q_out, iterations=iterations)
        return q_out.numpy()[:, :6].astype(np.float64)
