"""The paper's reward, eqs. (1)-(11), one thread per world, each term in its own column.

A is the nut centre, B the tool centre point (the fingertip midpoint), C the target above the
bolt. NU (eq. 11) is 1 once the nut is within `separation_band` of C in z: the separation point.
R_z and A_g are the policy's z-rotation and gripper actions in [-1, 1] (A_g < 0 closes).
J_TH (eq. 10) is +1 while the wrist should turn the nut off (JT = -1) and -1 while it winds back.
Which printed details we follow and which we read by their description: docs/reward.md.

Beyond the paper, `progress` pays the nut's progress toward C as a potential difference,
Phi(A') - Phi(A), with Phi minus the nut's distance from C in height (at most C's height above
the floor) and minus its distance from C's vertical axis (capped at `progress_xy_cap`), in
metres, times `progress_per_m`: it telescopes, so no motion that leaves the nut where it was can
farm it. On the thread the nut sits on the axis and Phi rises with it; off the thread the two
distances keep the held nut at C, where success is judged within a few millimetres, and a nut
carried past C pays back what it overshoots. Every term is multiplied by its weight
in `RewardSpec.weights` (the preset, `RewardParams.preset`); the columns hold weighted values.
"""

from __future__ import annotations

import warp as wp

TERM_NAMES = ("bb1", "bb2", "im", "nt1", "nt2", "b", "s", "tl", "progress")
"""Columns of the reward-term array, in the order of eq. (1), then ours."""

TERM_COUNT = wp.constant(len(TERM_NAMES))
# Each term's column, from TERM_NAMES: the kernel writes by these names, never by number.
TERM_BB1 = wp.constant(TERM_NAMES.index("bb1"))
TERM_BB2 = wp.constant(TERM_NAMES.index("bb2"))
TERM_IM = wp.constant(TERM_NAMES.index("im"))
TERM_NT1 = wp.constant(TERM_NAMES.index("nt1"))
TERM_NT2 = wp.constant(TERM_NAMES.index("nt2"))
TERM_B = wp.constant(TERM_NAMES.index("b"))
TERM_S = wp.constant(TERM_NAMES.index("s"))
TERM_TL = wp.constant(TERM_NAMES.index("tl"))
TERM_PROGRESS = wp.constant(TERM_NAMES.index("progress"))
weights_vec = wp.types.vector(length=len(TERM_NAMES), dtype=float)


@wp.struct
class RewardSpec:
    separation_band: float
    bb_xy_scale: float
    bb_z_scale: float
    bb_max_after_separation: int
    im_pre_separation: int
    im_near_nut_only: int
    nt1_pre_separation: int
    nt1_sign: float
    s_rotation_threshold: float
    tl_band: float
    tl_bonus: float
    time_reward: int
    progress_per_m: float
    """Reward per metre of nut rise toward C (progress_per_turn / pitch)."""
    progress_floor: float
    """Nut heights below this count as this [m] (a dropped nut loses its progress once, not more)."""
    progress_xy_cap: float
    """Distances from C's axis beyond this count as this [m] (a nut that falls aside loses it once)."""
    held_over_c_radius: float
    """> 0: r_NT2, r_B, r_S and r_TL pay only with the nut this close to C's axis [m]."""
    weights: weights_vec


@wp.func
def below(x: float, limit: float, yes: float, no: float) -> float:
    """{x < limit -> {yes || no}}"""
    if x < limit:
        return yes
    return no


@wp.func
def r_bb1(spec: RewardSpec, d_xy: float, d_z: float) -> float:
    """Eq. (2): minus the normalised TCP-nut distance inside the boundary, -1 outside (per axis)."""
    xy = d_xy / spec.bb_xy_scale
    z = d_z / spec.bb_z_scale
    return below(xy, 0.3, -xy, -1.0) + below(z, 0.15, -z, -1.0)


@wp.func
def r_bb2(spec: RewardSpec, d_xy: float, d_z: float) -> float:
    """Eq. (3): 1 inside the inner boundary in both xy and z."""
    return below(d_xy / spec.bb_xy_scale, 0.15, 1.0, 0.0) * below(d_z / spec.bb_z_scale, 0.1, 1.0, 0.0)


@wp.func
def r_im(j_th: float, rot_z: float, grip: float) -> float:
    """Eq. (4) without its gate: turn with the wrist's current direction, close while turning."""
    return below(0.0, j_th * rot_z, 3.0, -1.0) + below(j_th * grip, 0.0, 3.0, -1.0)


@wp.func
def r_nt1(spec: RewardSpec, d_z_ac: float) -> float:
    """Eq. (5) without its gate: the log of the nut's z distance to C, clamped to [-2, 5]."""
    v = spec.nt1_sign * 2.0 * wp.log10(1.0e-5 + 10.0 * wp.abs(d_z_ac)) / 0.55
    return wp.clamp(v, -2.0, 5.0)


@wp.func
def r_nt2(spec: RewardSpec, d_z_ac: float) -> float:
    """Eq. (6): linear in the progress from the separation point to C, 0 to 50."""
    return below(d_z_ac, spec.separation_band, 50.0 * wp.abs(spec.separation_band - d_z_ac) / spec.separation_band, 0.0)


@wp.func
def r_s(spec: RewardSpec, d_z_ac: float, rot_z: float, grip: float) -> float:
    """Eq. (8): after separation, pay for a still wrist and a closed gripper."""
    held = below(wp.abs(rot_z), spec.s_rotation_threshold, 6.0, 0.0) + below(grip, 0.0, 3.0, 0.0)
    return below(d_z_ac, spec.separation_band, held, 0.0)


@wp.func
def r_tl(spec: RewardSpec, d_z_ac: float, step: int, length: int) -> float:
    """Eq. (9): the success bonus, scaled by the remaining time (EL - CT) / EL in RT R variants."""
    scale = 1.0
    if spec.time_reward != 0:
        scale = float(length - step) / float(length)
    return below(d_z_ac, spec.tl_band, spec.tl_bonus * scale, 0.0)


@wp.func
def off_axis(nut: wp.vec3, target: wp.vec3) -> float:
    """The nut centre's distance from C's vertical axis [m]."""
    return wp.sqrt((target[0] - nut[0]) * (target[0] - nut[0]) + (target[1] - nut[1]) * (target[1] - nut[1]))


@wp.func
def progress_potential(spec: RewardSpec, nut: wp.vec3, target: wp.vec3) -> float:
    """Phi / progress_per_m [m]: minus the nut's capped distances from C in height and across."""
    dz = wp.min(wp.abs(target[2] - nut[2]), target[2] - spec.progress_floor)
    return -dz - wp.min(off_axis(nut, target), spec.progress_xy_cap)


@wp.kernel
def reward_kernel(
    spec: RewardSpec,
    nut_pos: wp.array[wp.vec3],
    tcp_pos: wp.array[wp.vec3],
    target: wp.vec3,
    actions: wp.array2d[float],
    wrist_direction: wp.array[wp.int32],
    separated_before: wp.array[wp.int32],
    step: wp.array[wp.int32],
    episode_len: wp.array[wp.int32],
    # outputs
    progress_potential_last: wp.array[float],
    terms: wp.array2d[float],
    reward: wp.array[float],
):
    """All positions in one frame per world [m]; `step` is CT, the steps taken this episode, and
    `episode_len` EL, this episode's length. `progress_potential_last` holds the progress
    potential of the previous step on entry (set at reset) and this step's on exit [m]."""
    w = wp.tid()
    a = nut_pos[w]
    ab = tcp_pos[w] - a
    d_xy = wp.sqrt(ab[0] * ab[0] + ab[1] * ab[1])
    d_z = wp.abs(ab[2])
    d_z_ac = wp.abs(target[2] - a[2])
    nu = below(d_z_ac, spec.separation_band, 1.0, 0.0)
    # JT = -1 turns the nut off; eq. (10) maps it to J_TH = +1.
    j_th = 1.0
    if wrist_direction[w] != -1:
        j_th = -1.0
    rot_z = actions[w, 5]
    grip = actions[w, 6]

    bb1 = r_bb1(spec, d_xy, d_z)
    bb2 = r_bb2(spec, d_xy, d_z)
    if spec.bb_max_after_separation != 0 and (nu > 0.0 or separated_before[w] != 0):
        bb1 = 0.0
        bb2 = 1.0
    pre = 1.0 - nu
    im_gate = nu
    if spec.im_pre_separation != 0:
        im_gate = pre
    if spec.im_near_nut_only != 0:
        im_gate = im_gate * r_bb2(spec, d_xy, d_z)  # only with the fingertips at the nut
    nt1_gate = nu
    if spec.nt1_pre_separation != 0:
        nt1_gate = pre

    im = r_im(j_th, rot_z, grip) * im_gate
    nt1 = r_nt1(spec, d_z_ac) * nt1_gate
    nt2 = r_nt2(spec, d_z_ac)
    b = below(d_z_ac, spec.separation_band, 9.0, 0.0)
    s = r_s(spec, d_z_ac, rot_z, grip)
    tl = r_tl(spec, d_z_ac, step[w], episode_len[w])
    if spec.held_over_c_radius > 0.0:
        # Eqs. (6)-(9) judge the nut by its height alone; beyond the paper, pay them only over C.
        if off_axis(a, target) >= spec.held_over_c_radius:
            nt2 = 0.0
            b = 0.0
            s = 0.0
            tl = 0.0
    phi = progress_potential(spec, a, target)
    progress = spec.progress_per_m * (phi - progress_potential_last[w])
    progress_potential_last[w] = phi
    values = weights_vec()
    values[TERM_BB1] = bb1
    values[TERM_BB2] = bb2
    values[TERM_IM] = im
    values[TERM_NT1] = nt1
    values[TERM_NT2] = nt2
    values[TERM_B] = b
    values[TERM_S] = s
    values[TERM_TL] = tl
    values[TERM_PROGRESS] = progress
    total = float(0.0)
    for k in range(TERM_COUNT):
        v = spec.weights[k] * values[k]
        terms[w, k] = v
        total += v
    reward[w] = total


@wp.kernel
def latch_progress_kernel(
    reset: wp.array[wp.int32], spec: RewardSpec, nut_pos: wp.array[wp.vec3], target: wp.vec3, progress_potential_last: wp.array[float]
):
    """A world just reset starts its progress potential from its new nut position."""
    w = wp.tid()
    if reset[w] != 0:
        progress_potential_last[w] = progress_potential(spec, nut_pos[w], target)
