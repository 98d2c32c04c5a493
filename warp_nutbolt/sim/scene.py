"""Build the batched scene: per world a UR5e with a Hand-E, a fixed bolt and a nut on its thread.

Worlds are copies of one world builder (`ModelBuilder.replicate`); a global ground plane catches
dropped nuts. Collision groups (Newton: a positive group meets itself and negative groups; a
negative group meets everything but itself):

    arm + gripper  -2   never themselves, nor the ground
    ground         -2
    nut             1
    bolt            2 (helix: the thread model owns nut-bolt contact) or 1 (sdf: real contact)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import newton
import newton.solvers
import numpy as np
import trimesh
import warp as wp

from warp_nutbolt.assets.hand_e import GripperHandles
from warp_nutbolt.assets.nut_bolt_mesh import cached_mesh, nut_yaw_on_thread
from warp_nutbolt.assets.robot import add_robot
from warp_nutbolt.assets.ur5e import ArmHandles
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.collision_groups import GROUP_ROBOT
from warp_nutbolt.sim.thread_models import thread_model_class

STICTION_WELD = "grip_stiction"
"""Label of the weld from the gripper's housing to the nut (`HandEParams.stiction`)."""


@dataclass(frozen=True)
class WorldLayout:
    """Indices inside one world (before replication) and the counts that stride them."""

    arm: ArmHandles
    gripper: GripperHandles
    nut_body: int
    nut_shape: int
    bolt_shapes: tuple[int, ...]
    bodies: int
    shapes: int
    joints: int
    joint_coords: int
    joint_dofs: int


@dataclass(frozen=True)
class NutProperties:
    """Mass properties of the threaded nut, from its mesh."""

    mass: float
    """[kg]"""
    inertia: np.ndarray
    """Full inertia about the centre, shape (3, 3) [kg m^2]."""


@dataclass
class Scene:
    """A finalized batched model and where each world's parts sit in its arrays."""

    model: newton.Model
    cfg: SimConfig
    layout: WorldLayout
    global_shapes: int
    nut: NutProperties
    nut_meshes: dict
    """'nut' and 'bolt' TriangleMesh of the real geometry (for viewers, SDF and USD)."""
    start_nut_yaw: float
    """Nut yaw [rad] at the start height where its thread meets the bolt's."""

    @property
    def worlds(self) -> int:
        return self.cfg.worlds

    def body_index(self, local: int) -> np.ndarray:
        """Global body index of a per-world body in each world, shape (worlds,), int32."""
        return (np.arange(self.worlds) * self.layout.bodies + local).astype(np.int32)

    def shape_index(self, local: int) -> np.ndarray:
        return (self.global_shapes + np.arange(self.worlds) * self.layout.shapes + local).astype(np.int32)

    def coord_index(self, local: int) -> np.ndarray:
        return (np.arange(self.worlds) * self.layout.joint_coords + local).astype(np.int32)

    def dof_index(self, local: int) -> np.ndarray:
        return (np.arange(self.worlds) * self.layout.joint_dofs + local).astype(np.int32)

    def world_origins(self) -> np.ndarray:
        """Each world's robot base in the global frame [m], shape (worlds, 3), float64: where
        replicate put the world (the bolt's global position less its place in the base frame)."""
        return self.bolt_positions() - np.asarray(self.cfg.scene.bolt_position)

    def bolt_positions(self) -> np.ndarray:
        """Bolt base position in the world per world [m], shape (worlds, 3), float64; bolts are upright.

        Read from the bolt's static shape, so it includes whatever offset replicate gave each world.
        """
        xf = self.model.shape_transform.numpy()[self.shape_index(self.layout.bolt_shapes[0])]
        return xf[:, :3].astype(np.float64)


def nut_mass_properties(spec) -> NutProperties:
    mesh = cached_mesh("nut", spec)
    tm = trimesh.Trimesh(mesh.vertices, mesh.triangles, process=False)
    tm.density = spec.nut_density
    inertia = np.asarray(tm.moment_inertia)  # about the centre of mass, which is the origin
    return NutProperties(mass=float(tm.mass), inertia=inertia)


def grasp_yaw(nut_yaw: float) -> float:
    """Tool yaw [rad] (tool pointing down) at which the finger pads face two of the nut's flats."""
    return nut_yaw + 0.5 * math.pi


def start_arm_pose(cfg: SimConfig, nut_yaw: float) -> np.ndarray:
    """Arm joint angles [rad], shape (6,): tool pointing down, `start_tcp_clearance` above the nut."""
    from warp_nutbolt.sim.arm_ik import ArmIK, tool_down_quat

    target = np.asarray(cfg.scene.bolt_position) + [0.0, 0.0, cfg.nut_bolt.start_nut_height + cfg.scene.start_tcp_clearance]
    ik = ArmIK(cfg, 1)
    q = ik.solve(target[None], tool_down_quat(grasp_yaw(nut_yaw))[None], np.asarray(cfg.scene.ik_seed)[None])
    return q[0]


def build_world(cfg: SimConfig, nut: NutProperties, meshes: dict, nut_yaw: float) -> tuple[newton.ModelBuilder, WorldLayout]:
    """One world: arm, gripper, bolt and nut, in the arm's base frame, the arm in its start pose."""
    spec = cfg.nut_bolt
    builder = newton.ModelBuilder()
    builder.rigid_gap = cfg.contact_gap
    robot_cfg = newton.ModelBuilder.ShapeConfig(density=0.0, collision_group=GROUP_ROBOT, mu=0.5)
    pad_cfg = newton.ModelBuilder.ShapeConfig(density=0.0, collision_group=GROUP_ROBOT, mu=cfg.gripper.pad_friction, mu_torsional=0.002)

    arm, gripper = add_robot(builder, cfg.robot, cfg.gripper, robot_cfg, pad_cfg, cfg.scene.start_finger_opening)
    for joint, angle in zip(arm.joints, start_arm_pose(cfg, nut_yaw)):
        builder.joint_q[builder.joint_q_start[joint]] = float(angle)

    bolt_pos = wp.vec3(*cfg.scene.bolt_position)
    bolt_xf = wp.transform(bolt_pos, wp.quat_identity())
    thread_model = thread_model_class(cfg.thread)
    bolt_shapes = thread_model.add_bolt_shapes(builder, cfg, meshes, bolt_xf)

    nut_start = wp.transform(
        bolt_pos + wp.vec3(0.0, 0.0, spec.start_nut_height), wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), nut_yaw)
    )
    nut_body = builder.add_body(
        xform=nut_start,
        mass=nut.mass,
        inertia=wp.mat33(*nut.inertia.flatten().tolist()),
        lock_inertia=True,
        label="nut",
    )
    nut_shape = thread_model.add_nut_shape(builder, cfg, meshes, nut_body)
    if cfg.gripper.stiction:  # switched on and off per world as the pads take and leave the nut (sim/grip_stiction.py)
        newton.solvers.mujoco.add_equality_weld(builder, gripper.housing, nut_body, relpose=wp.transform_identity(), enabled=False, label=STICTION_WELD)

    layout = WorldLayout(
        arm=arm,
        gripper=gripper,
        nut_body=nut_body,
        nut_shape=nut_shape,
        bolt_shapes=bolt_shapes,
        bodies=builder.body_count,
        shapes=builder.shape_count,
        joints=builder.joint_count,
        joint_coords=builder.joint_coord_count,
        joint_dofs=builder.joint_dof_count,
    )
    return builder, layout


def build_scene(cfg: SimConfig) -> Scene:
    """Finalize `cfg.worlds` copies of the world on `cfg.device`."""
    meshes = {kind: cached_mesh(kind, cfg.nut_bolt) for kind in ("nut", "bolt")}
    nut = nut_mass_properties(cfg.nut_bolt)
    nut_yaw = nut_yaw_on_thread(cfg.nut_bolt.start_nut_height, cfg.nut_bolt.pitch, cfg.nut_bolt.right_hand)
    world, layout = build_world(cfg, nut, meshes, nut_yaw)

    scene = newton.ModelBuilder()
    scene.rigid_gap = cfg.contact_gap
    scene.add_ground_plane(cfg=newton.ModelBuilder.ShapeConfig(collision_group=GROUP_ROBOT, mu=0.5), label="ground")
    global_shapes = scene.shape_count
    scene.replicate(world, copy_count=cfg.worlds, spacing=(cfg.scene.world_spacing, cfg.scene.world_spacing, 0.0))
    model = scene.finalize(device=cfg.device)
    built = Scene(model=model, cfg=cfg, layout=layout, global_shapes=global_shapes, nut=nut, nut_meshes=meshes, start_nut_yaw=nut_yaw)
    _check_layout(built)
    return built


def _check_layout(scene: Scene) -> None:
    """The index arithmetic above must match what replicate did; fail loudly if Newton changes it."""
    labels = scene.model.body_label
    last = scene.worlds - 1
    nut = int(scene.body_index(scene.layout.nut_body)[last])
    if not labels[nut].endswith("nut"):
        raise RuntimeError(f"scene layout mismatch: body {nut} is {labels[nut]!r}, expected the nut of world {last}")
    world = scene.model.body_world.numpy()
    if world[nut] != last:
        raise RuntimeError(f"scene layout mismatch: body {nut} belongs to world {world[nut]}, expected {last}")
