"""Episode bookkeeping on device: step count, time limit, success, faults, Table I metrics, resets.

`finish_step_kernel` runs after the reward and decides, per world, whether the episode ended
(terminated, truncated at the time limit, or faulted), keeps the true final observation, and
flags the world for reset. `reset_worlds_kernel` then re-randomises exactly the flagged worlds;
every other world's arrays are left untouched, bit for bit.
"""

from __future__ import annotations

import warp as wp

from warp_nutbolt.kernels.helix import HelixSpec, helix_height, nut_pose_on_axis, write_free_joint_pose
from warp_nutbolt.kernels.observations import FORCE_COLUMN

METRIC_NAMES = (
    "fingertip_nut_xy", "fingertip_nut_z", "nut_target", "separated", "success",
    "in_box", "grasped", "lifted", "turns_to_go",
)  # fmt: skip
"""Per-step Table I quantities [m] and flags (1.0 / 0.0), columns of the metrics array, then the
phase metrics that show where learning stalls: the fingertips inside r_BB2's box, both fingers
pressing on the nut, the nut within r_TL's band of target C, and the turns left to separation."""

LOG_NAMES = ("faults", "episodes", "successes", "nonfinite_actions")
"""Counters since the environment was made (int32)."""

# Columns of the metrics array and slots of the log, from the name tables above.
FINGERTIP_NUT_XY = wp.constant(METRIC_NAMES.index("fingertip_nut_xy"))
FINGERTIP_NUT_Z = wp.constant(METRIC_NAMES.index("fingertip_nut_z"))
NUT_TARGET = wp.constant(METRIC_NAMES.index("nut_target"))
SEPARATED = wp.constant(METRIC_NAMES.index("separated"))
SUCCESS = wp.constant(METRIC_NAMES.index("success"))
IN_BOX = wp.constant(METRIC_NAMES.index("in_box"))
GRASPED = wp.constant(METRIC_NAMES.index("grasped"))
LIFTED = wp.constant(METRIC_NAMES.index("lifted"))
TURNS_TO_GO = wp.constant(METRIC_NAMES.index("turns_to_go"))
LOG_FAULTS = wp.constant(LOG_NAMES.index("faults"))
PAPER_START_KIND = wp.constant(3)
"""The start kind (kernels/curriculum_count.START_KINDS) the reset gives an episode that begins at
the paper's start; the other kinds are read at the first step."""
LOG_EPISODES = wp.constant(LOG_NAMES.index("episodes"))
LOG_SUCCESSES = wp.constant(LOG_NAMES.index("successes"))
LOG_NONFINITE_ACTIONS = wp.constant(LOG_NAMES.index("nonfinite_actions"))


@wp.struct
class EpisodeSpec:
    separation_band: float
    success_z: float
    success_xy: float
    terminate_on_success: int
    max_joint_speed: float
    max_nut_distance: float
    target: wp.vec3
    bb_xy_scale: float
    bb_z_scale: float
    lifted_band: float
    grasp_force: float
    """Both fingers press on the nut with at least this force [N]: 'grasped'."""
    pitch: float


@wp.kernel
def advance_step_kernel(step: wp.array[wp.int32]):
    step[wp.tid()] += 1


@wp.func
def world_is_sound(
    spec: EpisodeSpec,
    w: int,
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    arm_coords: wp.array2d[wp.int32],
    arm_dofs: wp.array2d[wp.int32],
    nut: wp.vec3,
    obs: wp.array2d[float],
    obs_dim: int,
    reward: float,
) -> bool:
    for j in range(6):
        if not wp.isfinite(joint_q[arm_coords[w, j]]):
            return False
        v = joint_qd[arm_dofs[w, j]]
        if not wp.isfinite(v) or wp.abs(v) > spec.max_joint_speed:
            return False
    if not wp.isfinite(nut) or wp.length(nut - wp.vec3(spec.target[0], spec.target[1], 0.0)) > spec.max_nut_distance:
        return False
    for i in range(obs_dim):
        if not wp.isfinite(obs[w, i]):
            return False
    return wp.isfinite(reward)


@wp.kernel
def finish_step_kernel(
    spec: EpisodeSpec,
    obs_dim: int,
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    arm_coords: wp.array2d[wp.int32],
    arm_dofs: wp.array2d[wp.int32],
    nut_pos: wp.array[wp.vec3],
    tcp_pos: wp.array[wp.vec3],
    step: wp.array[wp.int32],
    episode_len: wp.array[wp.int32],
    obs: wp.array2d[float],
    # outputs
    reward: wp.array[float],
    terms: wp.array2d[float],
    separated: wp.array[wp.int32],
    final_obs: wp.array2d[float],
    terminated: wp.array[wp.bool],
    truncated: wp.array[wp.bool],
    fault: wp.array[wp.bool],
    done: wp.array[wp.int32],
    metrics: wp.array2d[float],
    log: wp.array[wp.int32],
):
    w = wp.tid()
    a = nut_pos[w]
    ab = tcp_pos[w] - a
    ac = spec.target - a
    d_xy_ac = wp.sqrt(ac[0] * ac[0] + ac[1] * ac[1])
    d_z_ac = wp.abs(ac[2])
    if d_z_ac < spec.separation_band:
        separated[w] = 1
    success = d_z_ac < spec.success_z and d_xy_ac < spec.success_xy
    metrics[w, FINGERTIP_NUT_XY] = wp.sqrt(ab[0] * ab[0] + ab[1] * ab[1])
    metrics[w, FINGERTIP_NUT_Z] = wp.abs(ab[2])
    metrics[w, NUT_TARGET] = wp.length(ac)
    metrics[w, SEPARATED] = float(separated[w])
    metrics[w, SUCCESS] = wp.where(success, 1.0, 0.0)
    in_box = metrics[w, FINGERTIP_NUT_XY] / spec.bb_xy_scale < 0.15 and metrics[w, FINGERTIP_NUT_Z] / spec.bb_z_scale < 0.1  # r_BB2's box (eq. 3)
    metrics[w, IN_BOX] = wp.where(in_box, 1.0, 0.0)
    f_pos = wp.vec3(obs[w, FORCE_COLUMN], obs[w, FORCE_COLUMN + 1], obs[w, FORCE_COLUMN + 2])
    f_neg = wp.vec3(obs[w, FORCE_COLUMN + 3], obs[w, FORCE_COLUMN + 4], obs[w, FORCE_COLUMN + 5])
    grasped = wp.length(f_pos) > spec.grasp_force and wp.length(f_neg) > spec.grasp_force
    metrics[w, GRASPED] = wp.where(grasped, 1.0, 0.0)
    metrics[w, LIFTED] = wp.where(d_z_ac < spec.lifted_band, 1.0, 0.0)
    metrics[w, TURNS_TO_GO] = wp.max(d_z_ac - spec.separation_band, 0.0) / spec.pitch

    sound = world_is_sound(spec, w, joint_q, joint_qd, arm_coords, arm_dofs, a, obs, obs_dim, reward[w])
    term = success and spec.terminate_on_success != 0
    trunc = step[w] >= episode_len[w]
    if not sound:
        # A fault is no outcome of the task: end the episode as cut short, with nothing to learn from.
        term = False
        trunc = True
        reward[w] = 0.0
        for k in range(terms.shape[1]):
            terms[w, k] = 0.0
        wp.atomic_add(log, LOG_FAULTS, 1)
    for i in range(obs_dim):
        v = obs[w, i]
        final_obs[w, i] = wp.where(wp.isfinite(v), v, 0.0)
    terminated[w] = term
    truncated[w] = trunc
    fault[w] = not sound
    ended = term or trunc
    done[w] = wp.where(ended, 1, 0)
    if ended:
        wp.atomic_add(log, LOG_EPISODES, 1)
        if success:
            wp.atomic_add(log, LOG_SUCCESSES, 1)


@wp.kernel
def count_nonfinite_actions_kernel(actions: wp.array2d[float], log: wp.array[wp.int32]):
    w, i = wp.tid()
    if not wp.isfinite(actions[w, i]):
        wp.atomic_add(log, LOG_NONFINITE_ACTIONS, 1)


@wp.struct
class ResetSpec:
    seed: int
    arm_noise: float
    nut_turn_noise: float
    length_min: int
    length_max: int
    """Each episode's length is drawn uniformly from [length_min, length_max] policy steps."""
    lower: wp.array[float]
    upper: wp.array[float]
    min_turns_left: float
    turns_left_max: wp.array[float]
    """One value: the curriculum stage's most turns to separation at the start; < 0 is the
    paper's start (an array, so that a captured graph sees a stage change)."""
    bank_count: wp.array[wp.int32]
    """One value: draw the start from the first this many states of the bank (0: no bank)."""
    bank_band_first: wp.array[wp.int32]
    """One value: the stage's new states are bank_band_first .. bank_count - 1 (those with more
    turns to go than the stage before allowed; 0 at stage 0) ..."""
    band_share: float
    """... and this share of the starts is drawn from them alone, the rest from all the stage's."""
    replay_share: float
    """At the paper's start (turns_left_max < 0), the share of starts drawn from the first
    bank_count states of the bank instead (bank_count is 0 there unless it replays)."""
    bank_arm: wp.array2d[float]
    """Start states, fewest turns to go first: arm joints [S, 6] [rad] ..."""
    bank_finger: wp.array2d[float]
    """... each finger's opening [S, 2] [m] (they may differ while the nut shifts in the grip) ..."""
    bank_command: wp.array2d[float]
    """... the expert's command then, arm joints and finger opening [S, 7] ..."""
    bank_theta: wp.array[float]
    """... the nut's thread angle [S] [rad] ..."""
    bank_height: wp.array[float]
    """... its centre's height above the bolt base [S] [m] ..."""
    bank_nut_pose: wp.array[wp.transform]
    """... its pose [S]: centre relative to the bolt base [m], orientation (xyzw), where a nut
    off the thread starts (in the pads as the expert held it, not where the thread let it go) ..."""
    bank_step: wp.array[wp.int32]
    """... and the expert's policy step there [S]."""
    expert_time: int
    """1: a start drawn from the bank begins at its bank_step (within the episode), not at 0."""


@wp.kernel
def reset_worlds_kernel(
    spec: ResetSpec,
    helix: HelixSpec,
    reset: wp.array[wp.int32],
    start_command: wp.array2d[float],
    arm_coords: wp.array2d[wp.int32],
    arm_dofs: wp.array2d[wp.int32],
    finger_coords: wp.array2d[wp.int32],
    finger_dofs: wp.array2d[wp.int32],
    nut_coord: wp.array[wp.int32],
    nut_dof: wp.array[wp.int32],
    bolt_position: wp.array[wp.vec3],
    # outputs
    episode_index: wp.array[wp.int32],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    joint_target_q: wp.array[float],
    command: wp.array2d[float],
    command_start: wp.array2d[float],
    applied_action: wp.array2d[float],
    step: wp.array[wp.int32],
    episode_len: wp.array[wp.int32],
    separated: wp.array[wp.int32],
    wrist_direction: wp.array[wp.int32],
    engaged: wp.array[wp.int32],
    thread_angle: wp.array[float],
    start_kind: wp.array[wp.int32],
):
    """Re-randomise each flagged world's start (the thread model and the solver then reset their
    own state for the same flags: Simulator.after_reset)."""
    w = wp.tid()
    if reset[w] == 0:
        return
    episode_index[w] += 1
    # One random stream per (world, episode), seeded seed + w: a world's start never depends on
    # the others, and world w of a batch replays as world 0 of a batch seeded seed + w.
    rng = wp.rand_init(spec.seed + w, episode_index[w])
    stage = spec.turns_left_max[0]
    banked = stage >= 0.0 and spec.bank_count[0] > 0
    if stage < 0.0 and spec.bank_count[0] > 0:
        banked = wp.randf(rng) < spec.replay_share
    if stage < 0.0 and not banked:
        start_kind[w] = PAPER_START_KIND
    pick = int(0)
    if banked:
        first = int(0)
        # Only with a band to draw from, so that band_share=0 keeps the stream it always had.
        if spec.band_share > 0.0 and spec.bank_band_first[0] > 0 and spec.bank_band_first[0] < spec.bank_count[0]:
            if wp.randf(rng) < spec.band_share:
                first = spec.bank_band_first[0]
        pick = wp.randi(rng, first, spec.bank_count[0])
    for j in range(6):
        qj = start_command[w, j] + spec.arm_noise * wp.randf(rng, -1.0, 1.0)
        cj = qj
        if banked:
            # The expert's joints where they were, and its command where it was: the PD drives
            # keep pulling (against gravity, and the fingers squeezing the nut) as they did.
            qj = spec.bank_arm[pick, j]
            cj = spec.bank_command[pick, j]
        qj = wp.clamp(qj, spec.lower[j], spec.upper[j])
        cj = wp.clamp(cj, spec.lower[j], spec.upper[j])
        joint_q[arm_coords[w, j]] = qj
        joint_qd[arm_dofs[w, j]] = 0.0
        joint_target_q[arm_coords[w, j]] = cj
        command[w, j] = cj
        command_start[w, j] = cj
    fc = start_command[w, 6]
    if banked:
        fc = spec.bank_command[pick, 6]
    command[w, 6] = fc
    command_start[w, 6] = fc
    for k in range(2):
        f = start_command[w, 6]
        if banked:
            f = spec.bank_finger[pick, k]
        joint_q[finger_coords[w, k]] = f
        joint_qd[finger_dofs[w, k]] = 0.0
        joint_target_q[finger_coords[w, k]] = fc
    for i in range(7):
        applied_action[w, i] = 0.0

    theta = spec.nut_turn_noise * 6.283185307179586 * wp.randf(rng, -1.0, 1.0)
    if banked:
        theta = spec.bank_theta[pick]
    elif stage >= 0.0:
        # Curriculum: the nut starts `left` turns short of the separation point.
        left = wp.randf(rng, spec.min_turns_left, wp.max(stage, spec.min_turns_left))
        theta = (helix.separation_height - helix.start_height) / helix.lead - left * 6.283185307179586 * wp.sign(helix.lead)
    height = helix_height(helix, theta)
    on_thread = 1
    if banked:
        # A banked nut may be off the thread, held on its way up: its own height, and the yaw it
        # left the thread with (the thread angle stops at release).
        height = spec.bank_height[pick]
        if height >= helix.separation_height:
            on_thread = 0
    pose = nut_pose_on_axis(helix, bolt_position[w], height, theta)
    if on_thread == 0:
        held = spec.bank_nut_pose[pick]
        pose = wp.transform(bolt_position[w] + wp.transform_get_translation(held), wp.transform_get_rotation(held))
    write_free_joint_pose(pose, nut_coord[w], joint_q)
    for i in range(6):
        joint_qd[nut_dof[w] + i] = 0.0
    engaged[w] = on_thread
    thread_angle[w] = theta
    step[w] = 0
    separated[w] = 0
    wrist_direction[w] = -1
    episode_len[w] = spec.length_min
    if spec.length_max > spec.length_min:
        episode_len[w] = wp.randi(rng, spec.length_min, spec.length_max + 1)
    if banked and spec.expert_time != 0:
        step[w] = wp.min(spec.bank_step[pick], episode_len[w] - 1)


@wp.kernel
def articulation_mask_kernel(reset: wp.array[wp.int32], articulation_world: wp.array[wp.int32], mask: wp.array[wp.bool]):
    a = wp.tid()
    mask[a] = reset[articulation_world[a]] != 0
