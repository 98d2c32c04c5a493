"""The policy's observation, one thread per world, in the world's robot base frame.

Layout (OBS_FIELDS): nut pose, bolt pose, six arm joints and the finger opening, tool centre
point pose, each finger's contact force from the nut (Newton's SensorContact), the previous
action, the wrist direction JT of eq. (10) (r_IM pays by it, so the policy must see it: it is
hysteresis, not a function of the joints) and, for the RT I variants, the remaining time
(EL - CT) / EL. Poses are position [m] and xyzw quaternion with w >= 0 (one sign per rotation).
The same pass keeps JT: it flips when joint 6 reaches a joint limit.
"""

from __future__ import annotations

import warp as wp

OBS_FIELDS = (
    ("nut_position", 3),
    ("nut_quaternion", 4),
    ("bolt_position", 3),
    ("bolt_quaternion", 4),
    ("arm_joints", 6),
    ("finger_opening", 1),
    ("tcp_position", 3),
    ("tcp_quaternion", 4),
    ("finger_force_pos_y", 3),
    ("finger_force_neg_y", 3),
    ("previous_action", 7),
    ("wrist_direction", 1),
)
BASE_OBS_DIM = sum(n for _, n in OBS_FIELDS)
TIME_FIELD = ("remaining_time", 1)


def obs_columns(time_input: bool) -> dict[str, tuple[int, int]]:
    """Each field's [start, end) columns in the observation."""
    cols, at = {}, 0
    for name, size in OBS_FIELDS + ((TIME_FIELD,) if time_input else ()):
        cols[name] = (at, at + size)
        at += size
    return cols


# Each field's first column, from OBS_FIELDS: the kernel writes by these names, never by number.
_START = {name: start for name, (start, _) in obs_columns(True).items()}
NUT_POSE_COLUMN = wp.constant(_START["nut_position"])
"""Nut position, then its quaternion (write_pose)."""
BOLT_POSE_COLUMN = wp.constant(_START["bolt_position"])
ARM_JOINTS_COLUMN = wp.constant(_START["arm_joints"])
FINGER_OPENING_COLUMN = wp.constant(_START["finger_opening"])
TCP_POSE_COLUMN = wp.constant(_START["tcp_position"])
FORCE_COLUMN = wp.constant(_START["finger_force_pos_y"])
"""First of the two fingers' contact forces (+y finger xyz, then -y finger xyz)."""
PREVIOUS_ACTION_COLUMN = wp.constant(_START["previous_action"])
WRIST_COLUMN = wp.constant(_START["wrist_direction"])
TIME_COLUMN = wp.constant(_START["remaining_time"])


@wp.struct
class ObsSpec:
    tcp_offset: wp.vec3
    bolt_local: wp.vec3
    """Bolt base in the robot base frame [m] (the bolt is upright)."""
    wrist_lower: float
    """Joint 6 angle at which JT flips to +1 (winding back) [rad] ..."""
    wrist_upper: float
    """... and back to -1 (turning the nut off) [rad]."""
    time_input: int


@wp.func
def canonical(q: wp.quat) -> wp.quat:
    if q[3] < 0.0:
        return wp.quat(-q[0], -q[1], -q[2], -q[3])
    return q


@wp.func
def write_pose(obs: wp.array2d[float], w: int, col: int, p: wp.vec3, q: wp.quat):
    for i in range(3):
        obs[w, col + i] = p[i]
    c = canonical(q)
    for i in range(4):
        obs[w, col + 3 + i] = c[i]


@wp.kernel
def observe_kernel(
    spec: ObsSpec,
    body_q: wp.array[wp.transform],
    joint_q: wp.array[float],
    nut_body: wp.array[wp.int32],
    housing: wp.array[wp.int32],
    arm_coords: wp.array2d[wp.int32],
    finger_coords: wp.array2d[wp.int32],
    world_origin: wp.array[wp.vec3],
    finger_force: wp.array2d[wp.vec3],
    zero_forces: wp.array[wp.int32],
    applied_action: wp.array2d[float],
    step: wp.array[wp.int32],
    episode_len: wp.array[wp.int32],
    # outputs
    obs: wp.array2d[float],
    nut_pos: wp.array[wp.vec3],
    tcp_pos: wp.array[wp.vec3],
    wrist_direction: wp.array[wp.int32],
):
    """finger_force rows 2w and 2w + 1 hold world w's +y and -y finger, column 0 the nut."""
    w = wp.tid()
    origin = world_origin[w]
    nut = body_q[nut_body[w]]
    a = wp.transform_get_translation(nut) - origin
    hx = body_q[housing[w]]
    b = wp.transform_point(hx, spec.tcp_offset) - origin
    nut_pos[w] = a
    tcp_pos[w] = b

    write_pose(obs, w, NUT_POSE_COLUMN, a, wp.transform_get_rotation(nut))
    write_pose(obs, w, BOLT_POSE_COLUMN, spec.bolt_local, wp.quat_identity())
    for j in range(6):
        obs[w, ARM_JOINTS_COLUMN + j] = joint_q[arm_coords[w, j]]
    obs[w, FINGER_OPENING_COLUMN] = 0.5 * (joint_q[finger_coords[w, 0]] + joint_q[finger_coords[w, 1]])
    write_pose(obs, w, TCP_POSE_COLUMN, b, wp.transform_get_rotation(hx))
    keep = 1.0
    if zero_forces[w] != 0:
        keep = 0.0  # a world just reset has no contact yet
    for k in range(2):
        f = finger_force[2 * w + k, 0] * keep
        for i in range(3):
            obs[w, FORCE_COLUMN + 3 * k + i] = f[i]
    for i in range(7):
        obs[w, PREVIOUS_ACTION_COLUMN + i] = applied_action[w, i]
    if spec.time_input != 0:
        obs[w, TIME_COLUMN] = float(episode_len[w] - step[w]) / float(episode_len[w])

    q6 = joint_q[arm_coords[w, 5]]
    if q6 <= spec.wrist_lower:
        wrist_direction[w] = 1
    elif q6 >= spec.wrist_upper:
        wrist_direction[w] = -1
    obs[w, WRIST_COLUMN] = float(wrist_direction[w])
