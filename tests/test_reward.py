"""The reward kernel against a NumPy transcription of eqs. (1)-(11) at hand-picked states."""

import math

import numpy as np
import pytest
import warp as wp

from warp_nutbolt.config.task import REWARD_PRESETS, RewardParams
from warp_nutbolt.kernels.reward import TERM_NAMES, reward_kernel
from warp_nutbolt.tasks.kernel_specs import reward_spec

PAPER = RewardParams(preset="paper")

EL = 700
TARGET = np.array([0.45, 0.10, 0.0545])  # C: separation height 41.5 mm + band 13 mm
FLOOR = 0.0165  # the seated nut's centre: head 10 mm + half the 13 mm nut


def reference_terms(p: RewardParams, nut, tcp, action, jt, separated_before, step, time_reward):
    """Eqs. (2)-(11) in plain Python, with the choices documented in docs/reward.md."""
    d_xy = math.hypot(tcp[0] - nut[0], tcp[1] - nut[1])
    d_z = abs(tcp[2] - nut[2])
    d = abs(TARGET[2] - nut[2])
    nu = 1.0 if d < 0.013 else 0.0
    j_th = 1.0 if jt == -1 else -1.0
    rz, ag = action[5], action[6]
    bb1 = (-d_xy / 0.707 if d_xy / 0.707 < 0.3 else -1.0) + (-d_z / 0.05 if d_z / 0.05 < 0.15 else -1.0)
    bb2 = (1.0 if d_xy / 0.707 < 0.15 else 0.0) * (1.0 if d_z / 0.05 < 0.1 else 0.0)
    if nu or separated_before:
        bb1, bb2 = 0.0, 1.0
    im = ((3.0 if j_th * rz > 0 else -1.0) + (3.0 if j_th * ag < 0 else -1.0)) * (1 - nu)
    nt1 = min(max(-2 * math.log10(1e-5 + 10 * d) / 0.55, -2.0), 5.0) * (1 - nu)
    nt2 = 50.0 * abs(0.013 - d) / 0.013 if d < 0.013 else 0.0
    b = 9.0 if d < 0.013 else 0.0
    s = ((6.0 if abs(rz) < p.s_rotation_threshold else 0.0) + (3.0 if ag < 0 else 0.0)) if d < 0.013 else 0.0
    tl = (50.0 * ((EL - step) / EL if time_reward else 1.0)) if d < 0.005 else 0.0
    return [bb1, bb2, im, nt1, nt2, b, s, tl, 0.0]  # progress: 0 with the nut where it was


# (nut z, tcp offset from nut, action, JT, separated before, step): one row per world.
CASES = [
    (0.0225, (0.0, 0.0, 0.06), (0, 0, 0, 0, 0, 0.5, -0.5), -1, 0, 1),  # start: TCP above, outside the z boundary
    (0.0225, (0.001, 0.002, 0.003), (0, 0, 0, 0, 0, 0.5, -0.5), -1, 0, 10),  # grasping, inside both boundaries
    (0.0300, (0.15, 0.0, 0.004), (0, 0, 0, 0, 0, -0.2, 0.3), 1, 0, 20),  # winding back, xy between the boundaries
    (0.0300, (0.25, 0.0, 0.0), (0, 0, 0, 0, 0, 0.2, 0.3), 1, 0, 30),  # xy outside the outer boundary
    (0.0440, (0.0, 0.0, 0.001), (0, 0, 0, 0, 0, 0.05, -1.0), -1, 1, 300),  # just separated, held still and closed
    (0.0520, (0.0, 0.001, 0.0), (0, 0, 0, 0, 0, 0.5, 0.5), -1, 1, 420),  # within the r_TL band, turning and open
    (0.0545, (0.0, 0.0, 0.0), (0, 0, 0, 0, 0, 0.0, -1.0), -1, 1, 699),  # at C: success, one step before the limit
    (0.0050, (0.0, 0.0, 0.3), (0, 0, 0, 0, 0, 0.0, 0.0), -1, 1, 500),  # dropped on the ground after separating
]


def potential(z, off_axis):
    """The progress potential / (20 per pitch) [m]: minus the distances from C in height (at
    most C's height above the floor) and across (at most 13 mm)."""
    return -np.minimum(np.abs(TARGET[2] - np.asarray(z)), TARGET[2] - FLOOR) - np.minimum(off_axis, 0.013)


def run_kernel(p: RewardParams, time_reward: bool, previous_height=None, off_axis=None, previous_potential=None):
    """`previous_height`: each world's nut height at the last step (default: where it is now),
    on C's axis; `off_axis`: each nut's x offset from that axis now [m] (default 0);
    `previous_potential`: the last step's potential outright [m] (overrides previous_height)."""
    spec = reward_spec(p, time_reward, pitch=0.002, progress_floor=FLOOR)
    n = len(CASES)
    dx = np.zeros(n) if off_axis is None else np.asarray(off_axis)
    nut = np.array([[TARGET[0] + dx[k], TARGET[1], c[0]] for k, c in enumerate(CASES)])
    prev = potential(nut[:, 2] if previous_height is None else np.asarray(previous_height), 0.0)
    if previous_potential is not None:
        prev = np.asarray(previous_potential)
    tcp = nut + np.array([c[1] for c in CASES])
    actions = np.array([c[2] for c in CASES], dtype=np.float32)
    terms = wp.zeros((n, len(TERM_NAMES)), dtype=float, device="cpu")
    reward = wp.zeros(n, dtype=float, device="cpu")
    progress = wp.array(prev.astype(np.float32), dtype=float, device="cpu")
    wp.launch(
        reward_kernel,
        dim=n,
        inputs=[
            spec,
            wp.array(nut.astype(np.float32), dtype=wp.vec3, device="cpu"),
            wp.array(tcp.astype(np.float32), dtype=wp.vec3, device="cpu"),
            wp.vec3(*TARGET),
            wp.array(actions, dtype=float, device="cpu"),
            wp.array([c[3] for c in CASES], dtype=wp.int32, device="cpu"),
            wp.array([c[4] for c in CASES], dtype=wp.int32, device="cpu"),
            wp.array([c[5] for c in CASES], dtype=wp.int32, device="cpu"),
            wp.full(n, EL, dtype=wp.int32, device="cpu"),
        ],
        outputs=[progress, terms, reward],
        device="cpu",
    )
    return nut, tcp, actions, terms.numpy(), reward.numpy()


@pytest.mark.parametrize("time_reward", [False, True])
def test_every_term_matches_the_reference(time_reward):
    p = PAPER
    nut, tcp, actions, terms, reward = run_kernel(p, time_reward)
    for w, c in enumerate(CASES):
        ref = reference_terms(p, nut[w], tcp[w], actions[w], c[3], c[4], c[5], time_reward)
        np.testing.assert_allclose(terms[w], ref, rtol=1e-5, atol=1e-5, err_msg=f"case {w}: {dict(zip(TERM_NAMES, ref))}")
    np.testing.assert_allclose(reward, terms.sum(axis=1), rtol=1e-6, atol=1e-5)


def test_hand_checked_values():
    """A few values worked out by hand from the equations, independent of the reference above."""
    _, _, _, terms, _ = run_kernel(PAPER, time_reward=True)
    t = {name: terms[:, k] for k, name in enumerate(TERM_NAMES)}
    # Start: xy 0 -> -0; z 0.06 / 0.05 = 1.2 > 0.15 -> -1. Nut 32 mm below C:
    # r_NT1 = -2 log10(0.32001) / 0.55 = 1.7994.
    assert t["bb1"][0] == pytest.approx(-1.0)
    assert t["nt1"][0] == pytest.approx(-2 * math.log10(1e-5 + 0.32) / 0.55, rel=1e-5)
    assert t["im"][0] == pytest.approx(6.0)  # turning off (J_TH = 1, R_z > 0) with the gripper closing
    assert t["im"][3] == pytest.approx(2.0)  # winding back (J_TH = -1): turning forward costs 1, opening pays 3
    # Grasping: r_BB2 pays 1 inside 0.15 x 0.707 m in xy and 0.005 m in z.
    assert t["bb2"][1] == 1.0 and t["bb2"][2] == 0.0
    assert t["bb1"][2] == pytest.approx(-0.15 / 0.707 - 0.004 / 0.05, rel=1e-5)  # inside the outer boundary only
    # Just separated, 10.5 mm below C: r_NT2 = 50 x 2.5 / 13, r_B = 9, r_S = 6 + 3, r_IM gated off.
    assert t["nt2"][4] == pytest.approx(50 * 0.0025 / 0.013, rel=1e-4)
    assert (t["b"][4], t["s"][4], t["im"][4], t["nt1"][4]) == (9.0, 9.0, 0.0, 0.0)
    # In the band, turning: r_S pays only the closed-gripper half; r_TL = 50 x (700 - 420) / 700 = 20.
    assert t["s"][5] == 0.0 and t["tl"][5] == pytest.approx(20.0)
    # At C one step before the limit: r_NT2 = 50, r_TL = 50 / 700.
    assert t["nt2"][6] == pytest.approx(50.0) and t["tl"][6] == pytest.approx(50.0 / 700)
    # Dropped after separating: the boundary terms keep their maximum, r_B is gone.
    assert (t["bb1"][7], t["bb2"][7], t["b"][7]) == (0.0, 1.0, 0.0)


def test_printed_readings_are_selectable():
    """The literal printed equations remain available as config, and they differ where we said."""
    literal = RewardParams(preset="paper", im_gate="post_separation", nt1_gate="post_separation", nt1_sign=1.0, bb_max_after_separation=False)
    _, _, _, ours, _ = run_kernel(PAPER, time_reward=False)
    _, _, _, printed, _ = run_kernel(literal, time_reward=False)
    assert printed[0, TERM_NAMES.index("nt1")] == 0.0  # printed: NU gates r_NT1 off before separation
    assert printed[4, TERM_NAMES.index("im")] != 0.0  # printed: r_IM only after separation
    assert printed[7, TERM_NAMES.index("bb1")] == -1.0  # the drop is penalised again (z outside the boundary)
    assert not np.allclose(ours, printed)


def test_ideal_motion_near_the_nut_only():
    """With im_near_nut_only, r_IM pays only inside r_BB2's boundary (case 1: at the nut), not
    for the same motion 60 mm above it (case 0)."""
    _, _, _, base, _ = run_kernel(PAPER, time_reward=False)
    _, _, _, gated, _ = run_kernel(RewardParams(preset="paper", im_near_nut_only=True), time_reward=False)
    im = TERM_NAMES.index("im")
    assert base[0, im] == 6.0 and gated[0, im] == 0.0
    assert base[1, im] == gated[1, im] == 6.0


@pytest.mark.parametrize("time_reward", [False, True])
def test_progress_preset_weights_the_paper_terms_and_pays_the_potential_difference(time_reward):
    """The progress preset: each paper term times its weight, plus 20 per pitch of rise toward C
    since the last step, the heights clamped to [floor, C] (NumPy reference)."""
    p = RewardParams()
    assert p.preset == "progress"
    nut_z = np.array([c[0] for c in CASES])
    previous = nut_z - np.array([0.0005, -0.001, 0.002, 0.0, 0.0001, 0.0, 0.003, -0.05])  # last step's heights
    nut, _, actions, terms, reward = run_kernel(p, time_reward, previous_height=previous)
    _, _, _, paper_terms, _ = run_kernel(PAPER, time_reward)
    w = np.array([REWARD_PRESETS["progress"][n] for n in TERM_NAMES])
    k = TERM_NAMES.index("progress")
    expected_progress = 20.0 / 0.002 * (potential(nut_z, 0.0) - potential(previous, 0.0))
    np.testing.assert_allclose(terms[:, k], expected_progress, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.delete(terms, k, axis=1), np.delete(paper_terms * w, k, axis=1), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(reward, terms.sum(axis=1), rtol=1e-6, atol=1e-4)
    # Hand-checked: half a millimetre up is a quarter turn, 5 reward; a drop from 0.5 mm above C
    # to the ground costs the 0.5 mm back to C and the rest only as far as the floor.
    assert terms[0, k] == pytest.approx(5.0, rel=1e-3)
    assert terms[7, k] == pytest.approx(-20.0 / 0.002 * (TARGET[2] - FLOOR - 0.0005), rel=1e-3)
    # Case 6 sits at C: from 1 mm below it pays 10, from 1 mm above it too (overshoot pays back).
    for before in (0.0535, 0.0555):
        heights = [c[0] for c in CASES]
        heights[6] = before
        _, _, _, arrived, _ = run_kernel(p, time_reward, previous_height=heights)
        assert arrived[6, k] == pytest.approx(10.0, rel=1e-3)


def test_progress_pays_the_approach_to_c_axis_too():
    """The potential's axis part, minus the distance from C's axis capped at 13 mm (NumPy
    reference): 1 mm toward the axis at the same height pays 10 (20 per pitch), and
    distances beyond the cap count as the cap."""
    nut_z = np.array([c[0] for c in CASES])
    now = np.array([0.001, 0.0, 0.002, 0.02, 0.0, 0.0005, 0.0, 0.05])  # off the axis now [m]
    before = np.array([0.002, 0.001, 0.002, 0.03, 0.0, 0.0, 0.0, 0.0])  # ... and at the last step
    prev = potential(nut_z, before)
    _, _, _, terms, _ = run_kernel(RewardParams(), False, off_axis=now, previous_potential=prev)
    k = TERM_NAMES.index("progress")
    expected = 20.0 / 0.002 * (np.minimum(before, 0.013) - np.minimum(now, 0.013))
    np.testing.assert_allclose(terms[:, k], expected, rtol=1e-4, atol=1e-3)
    assert terms[0, k] == pytest.approx(10.0, rel=1e-3) and terms[1, k] == pytest.approx(10.0, rel=1e-3)
    assert terms[3, k] == pytest.approx(0.0, abs=1e-3)  # 30 mm to 20 mm away: both beyond the cap
    assert terms[5, k] == pytest.approx(-5.0, rel=1e-3)


def test_post_separation_terms_can_be_held_to_c_axis():
    """With held_over_c_radius = 5 mm, r_NT2, r_B, r_S and r_TL pay as before for a nut 2 mm off
    C's axis and nothing for one 6 mm off (cases 4 and 5: separated, within r_TL's band); the
    terms before separation (case 1) are untouched. The paper's reading (0) pays both."""
    off = np.zeros(len(CASES))
    off[1], off[4], off[5] = 0.006, 0.002, 0.006
    p = RewardParams(preset="paper", held_over_c_radius=0.005)
    _, _, _, gated, _ = run_kernel(p, False, off_axis=off, previous_potential=potential([c[0] for c in CASES], off))
    _, _, _, paper, _ = run_kernel(PAPER, False, off_axis=off, previous_potential=potential([c[0] for c in CASES], off))
    post = [TERM_NAMES.index(n) for n in ("nt2", "b", "s", "tl")]
    assert paper[5, post].sum() > 0.0 and np.all(gated[5, post] == 0.0)
    np.testing.assert_allclose(gated[4], paper[4], atol=1e-5)
    np.testing.assert_allclose(gated[1], paper[1], atol=1e-5)
    assert gated[4, TERM_NAMES.index("b")] == 9.0
    # Unset, the radius is the preset's: 5 mm for ours (the default), 0 for the paper's.
    assert RewardParams().over_c_radius == 0.005 and PAPER.over_c_radius == 0.0
    _, _, _, default, _ = run_kernel(RewardParams(), False, off_axis=off, previous_potential=potential([c[0] for c in CASES], off))
    assert np.all(default[5, post] == 0.0)
