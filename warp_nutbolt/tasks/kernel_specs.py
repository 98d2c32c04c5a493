"""The constants each of the unscrewing task's kernels reads (controller, motion profile,
observation, reward, episode bookkeeping), filled from the configs alone: what the env hands its
kernels, built where it can be read and tested without building a scene."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.config.task import REWARD_PRESETS, RewardParams, TaskConfig
from warp_nutbolt.kernels.controller import ControllerSpec
from warp_nutbolt.kernels.episode import EpisodeSpec
from warp_nutbolt.kernels.jerk_limited import ProfileSpec
from warp_nutbolt.kernels.observations import ObsSpec
from warp_nutbolt.kernels.reward import TERM_NAMES, RewardSpec, weights_vec
from warp_nutbolt.sim.jerk_limited import profile_bounds
from warp_nutbolt.sim.struct_fill import fill_struct


def controller_spec(sc: SimConfig, tc: TaskConfig, link_row: int) -> ControllerSpec:
    """The differential-IK controller's scales, per-step clips and tool offset; `link_row` is the
    wrist link's row in the articulation Jacobian."""
    robot, grip = sc.robot, sc.gripper
    c = ControllerSpec()
    c.position_scale = tc.controller.position_scale
    c.rotation_scale = tc.controller.rotation_scale
    c.damping = tc.controller.ik_damping
    c.arm_step = robot.velocity_limit * sc.policy_dt
    c.finger_step = grip.finger_speed * sc.policy_dt
    c.stroke = grip.stroke_per_finger
    c.tcp_offset = wp.vec3(0.0, 0.0, grip.tcp_offset)
    c.link_row = link_row
    c.hold_pose = int(tc.controller.hold_pose)
    return c


def profile_spec(sc: SimConfig) -> ProfileSpec:
    """The jerk-limited command profile's bounds at the physics step (robot.command_profile)."""
    bounds, _, high = profile_bounds(sc)
    p = ProfileSpec()
    p.dt = sc.physics_dt
    p.arm = wp.vec3d(*bounds[0])
    p.finger = wp.vec3d(*bounds[6])
    p.stroke = float(high[6])
    return p


def observation_spec(sc: SimConfig, tc: TaskConfig) -> ObsSpec:
    """The observation kernel's constants: the tool offset, the bolt in the robot base frame, the
    wrist's range less the flip margin, and whether the remaining time is observed."""
    robot, rw = sc.robot, tc.reward
    o = ObsSpec()
    o.tcp_offset = wp.vec3(0.0, 0.0, sc.gripper.tcp_offset)
    o.bolt_local = wp.vec3(*[float(x) for x in sc.scene.bolt_position])
    o.wrist_lower = robot.joint_lower[5] + rw.wrist_flip_margin
    o.wrist_upper = robot.joint_upper[5] - rw.wrist_flip_margin
    o.time_input = int(tc.time_input)
    return o


def reward_spec(params: RewardParams, time_reward: bool, pitch: float = 0.002, progress_floor: float = 0.0) -> RewardSpec:
    """The reward kernel's constants from the task's RewardParams (`progress_floor` [m] in the
    robot base frame: the seated nut's height)."""
    return fill_struct(
        RewardSpec,
        params,
        weights=weights_vec(*[REWARD_PRESETS[params.preset][name] for name in TERM_NAMES]),
        progress_per_m=params.progress_per_turn / pitch,
        progress_floor=progress_floor,
        held_over_c_radius=params.over_c_radius,
        im_pre_separation=params.im_gate == "pre_separation",
        nt1_pre_separation=params.nt1_gate == "pre_separation",
        time_reward=time_reward,
    )


def task_reward_spec(sc: SimConfig, tc: TaskConfig) -> RewardSpec:
    """`reward_spec` for this scene: progress counted from the seated nut's height."""
    nb = sc.nut_bolt
    seated = float(np.asarray(sc.scene.bolt_position)[2]) + nb.head_height + 0.5 * nb.nut_height
    return reward_spec(tc.reward, tc.time_reward, nb.pitch, seated)


def episode_spec(sc: SimConfig, tc: TaskConfig, target: wp.vec3) -> EpisodeSpec:
    """The episode kernel's constants: success and separation tolerances, fault limits, the
    target C, the boxes and bands the phase metrics use, the grasp force and the pitch."""
    rw = tc.reward
    e = EpisodeSpec()
    e.separation_band = rw.separation_band
    e.success_z = rw.success_z
    e.success_xy = rw.success_xy
    e.terminate_on_success = int(tc.terminate_on_success)
    e.max_joint_speed = tc.faults.max_joint_speed
    e.max_nut_distance = tc.faults.max_nut_distance
    e.target = target
    e.bb_xy_scale = rw.bb_xy_scale
    e.bb_z_scale = rw.bb_z_scale
    e.lifted_band = rw.tl_band
    e.grasp_force = tc.grasp_force
    e.pitch = sc.nut_bolt.pitch
    return e
