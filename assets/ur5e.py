"""A UR5e authored from its public DH table: six revolute joints, capsule links.

Each link body's frame is the DH frame after its joint; link i's capsule runs from joint i to
joint i+1 along the DH line, which folds the real arm's shoulder and elbow offsets onto that
line (kinematics exact, outline approximate). Masses are the paper's identified values,
centred on each capsule, with a solid-cylinder inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp


@dataclass(frozen=True)
class ArmHandles:
    """Indices of the arm inside one world's builder."""

    links: tuple[int, ...]
    """Body index of links 1..6 (link 6 carries the flange)."""
    joints: tuple[int, ...]
    """Joint index of joints 1..6."""


def dh_transform(d: float, a: float, alpha: float) -> wp.transform:
    """Tz(d) Tx(a) Rx(alpha): the fixed part of a standard DH step (theta applied by the joint)."""
    return wp.transform(wp.vec3(a, 0.0, d), wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), alpha))


def cylinder_inertia(mass: float, radius: float, length: float, axis: np.ndarray) -> wp.mat33:
    """Solid cylinder inertia about its centre [kg m^2], long axis along the unit vector `axis`."""
    i_axial = 0.5 * mass * radius**2
    i_trans = mass * (3 * radius**2 + length**2) / 12.0
    a = np.asarray(axis, dtype=np.float64)
    inertia = i_trans * np.eye(3) + (i_axial - i_trans) * np.outer(a, a)
    return wp.mat33(*inertia.flatten().tolist())


def add_ur5e(builder: newton.ModelBuilder, params, base: wp.transform, shape_cfg) -> ArmHandles:
    """Add the arm to `builder` with its base fixed at `base` in the world; returns its handles."""
    links, joints = [], []
    parent = -1
    for i in range(6):
        step = dh_transform(params.dh_d[i], params.dh_a[i], params.dh_alpha[i])
        # The previous joint's origin seen from this link's frame: the capsule runs from there to 0.
        start = np.array(wp.transform_point(wp.transform_inverse(step), wp.vec3(0.0, 0.0, 0.0)))
        length = float(np.linalg.norm(start))
        axis = start / length
        centre = 0.5 * start
        radius = params.link_radii[i]
        body = builder.add_link(
            mass=params.link_masses[i],
            com=wp.vec3(*centre),
            inertia=cylinder_inertia(params.link_masses[i], radius, length, axis),
            lock_inertia=True,
            label=f"ur5e_link{i + 1}",
        )
        capsule_frame = wp.transform(wp.vec3(*centre), wp.quat_between_vectors(wp.vec3(0.0, 0.0, 1.0), wp.vec3(*axis)))
        builder.add_shape_capsule(
            body, xform=capsule_frame, radius=radius, half_height=0.5 * length, cfg=shape_cfg, label=f"ur5e_link{i + 1}"
        )
        ke = params.joint_stiffness(i)
        joint = builder.add_joint_revolute(
            parent,
            body,
            parent_xform=base if parent < 0 else wp.transform_identity(),
            child_xform=wp.transform_inverse(step),
            axis=newton.Axis.Z,
            target_ke=ke,
            target_kd=params.joint_damping(i),
            limit_lower=params.joint_lower[i],
            limit_upper=params.joint_upper[i],
            effort_limit=params.effort_limit[i],
            velocity_limit=params.velocity_limit,
            friction=params.joint_friction(i),
            armature=params.joint_armature(i),
            label=f"ur5e_joint{i + 1}",
        )
        links.append(body)
        joints.append(joint)
        parent = body
    return ArmHandles(links=tuple(links), joints=tuple(joints))


def forward_kinematics(params, q: np.ndarray) -> np.ndarray:
    """Flange pose in the arm's base frame, 4x4, for joint angles q [rad] (NumPy reference)."""
    return link_frames(params, q)[-1]


def link_frames(params, q: np.ndarray) -> list[np.ndarray]:
    """The six link frames (4x4, in the arm's base frame; the last is the flange) for joint angles q [rad]."""
    pose, frames = np.eye(4), []
    for i in range(6):
        ct, st = math.cos(q[i]), math.sin(q[i])
        ca, sa = math.cos(params.dh_alpha[i]), math.sin(params.dh_alpha[i])
        step = np.array(
            [
                [ct, -st * ca, st * sa, params.dh_a[i] * ct],
                [st, ct * ca, -ct * sa, params.dh_a[i] * st],
                [0.0, sa, ca, params.dh_d[i]],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        pose = pose @ step
        frames.append(pose)
    return frames
