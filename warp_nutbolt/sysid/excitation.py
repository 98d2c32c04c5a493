"""An excitation trajectory designed so that the identified parameters show in the joint log.

Robot-dynamics practice (Swevers et al., 1997) excites the arm with a finite Fourier series per
joint and chooses its coefficients so that the identification problem is well conditioned. Ours:

    q_j(t) = c_j + w(t) sum_k [a_jk sin(2 pi k f0 t) + b_jk cos(2 pi k f0 t)],  k = 1..harmonics

around a centre pose c, with a window w(t) (a quintic ramp over `RAMP_S` at either end, so the
log starts and ends at rest at c). Each joint's series is scaled to the largest amplitude that
keeps it within its excursion cap, the speed, acceleration and jerk bounds (checked on the
samples the file holds, as `check-trajectory` does), and the whole trajectory is shrunk until
the tool and the wrist keep clear of the table and the bolt.

The criterion is the condition number of the identification Jacobian: the sensitivity of the
log's residuals (the swarm's cost, as a vector) to each searched parameter in its log
coordinate, by forward differences of batched MuJoCo-Warp rollouts of the nominal arm (D + 1
worlds per candidate). A cross-entropy search over the coefficients minimises it; every
candidate of a generation runs in one batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from warp_nutbolt.assets.ur5e import link_frames
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.sysid.arm_batch import ArmBatch, residual_vector
from warp_nutbolt.sysid.params import ParamSpace

CENTRE = (3 * math.pi / 4, -1.3, 0.6, -0.9, -math.pi / 2, 0.0)
"""Centre pose [rad] the search starts from: elbow up and tool down like the training pose,
turned 45 degrees away from the bolt about the base and raised (tool centre point 0.58 m above
the table, 0.37 m beside the bolt), so that the joints can swing far before the tool nears the
table; the search moves it by up to CENTRE_RANGE. (Starting from the training pose's IK seed
instead, the a-optimal design identified the masses no better: docs/sysid.md.)"""
EXCURSION = (0.8, 0.5, 0.8, 1.2, 1.2, 1.5)
"""Largest excursion of each joint from the centre [rad]: wide enough to turn gravity through
the wrist links' frames, small enough that the arm cannot reach itself."""
CENTRE_RANGE = 0.5
"""How far the search may move the centre pose from CENTRE, per joint [rad]."""
RAMP_S = 1.0
"""Window ramp at either end [s]."""
PERIOD_S = 5.0
"""Period of the base harmonic [s] (f0 = 0.2 Hz); harmonics 1..5 reach 1 Hz."""
HARMONICS = 5
TABLE_CLEARANCE = 0.12
"""Lowest allowed height of the tool centre point and of the elbow and wrist frames above the table [m]."""
BOLT_CLEARANCE = 0.15
"""Closest allowed horizontal distance of the tool centre point to the bolt's axis while it is
lower than the bolt's thread top plus this [m]."""
FD_STEP = 0.01
"""Forward-difference step of the Jacobian in log coordinates (1% of each value)."""


@dataclass
class Excitation:
    coefficients: np.ndarray
    """[6, harmonics, 2]: sine and cosine amplitudes before scaling (relative)."""
    scale: np.ndarray
    """[6]: per-joint factor that brings the series to its bounds."""
    seconds: float
    centre: np.ndarray

    def joints(self, t: np.ndarray) -> np.ndarray:
        """Joint angles [len(t), 6] at times t [s]."""
        return self.centre[None] + self.scale[None] * _series(self.coefficients, t)


def _window(t: np.ndarray, seconds: float) -> np.ndarray:
    s = np.clip(np.minimum(t, seconds - t) / RAMP_S, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def _series(coefficients: np.ndarray, t: np.ndarray, seconds: float | None = None) -> np.ndarray:
    """Unscaled windowed series [len(t), 6]."""
    seconds = float(t[-1]) if seconds is None else seconds
    k = np.arange(1, coefficients.shape[1] + 1)
    phase = 2 * math.pi * np.outer(t, k) / PERIOD_S  # [T, K]
    wave = np.sin(phase) @ coefficients[:, :, 0].T + np.cos(phase) @ coefficients[:, :, 1].T
    return _window(t, seconds)[:, None] * wave


def sample_times(seconds: float, rate: float) -> np.ndarray:
    return np.arange(round(seconds * rate) + 1) / rate


def fit_to_limits(coefficients: np.ndarray, seconds: float, rate: float, limits: MotionLimits, centre: np.ndarray, cfg: SimConfig) -> np.ndarray | None:
    """Per-joint scale [6] that brings the series to its excursion, speed, acceleration and jerk
    bounds (finite differences at `rate`, as the trajectory check computes them), shrunk until
    the tool keeps clear of the table and the bolt; None if no scale above 10% of that does."""
    t = sample_times(seconds, rate)
    x = _series(coefficients, t, seconds)
    dt = 1.0 / rate
    bounds = [(np.abs(x).max(0), np.asarray(EXCURSION))]
    for order, bound in ((1, limits.velocity), (2, limits.acceleration), (3, limits.jerk)):
        bounds.append((np.abs(np.diff(x, n=order, axis=0)).max(0) / dt**order, bound * 0.98))
    scale = np.min([b / np.maximum(peak, 1e-12) for peak, b in bounds], axis=0)
    lower, upper = np.asarray(limits.joint_lower), np.asarray(limits.joint_upper)
    coarse = x[:: max(1, int(rate / 20))]  # clearance at 20 Hz: the tool moves < 5 cm between checks
    for _ in range(22):  # shrink by 10% a step, down to 0.9^22 = 10%
        q = centre[None] + scale[None] * coarse
        if (q >= lower).all() and (q <= upper).all() and clear_of_obstacles(q, cfg):
            return scale
        scale = scale * 0.9
    return None


def clear_of_obstacles(q: np.ndarray, cfg: SimConfig) -> bool:
    """Whether every pose q [N, 6] keeps the tool centre point and the elbow and wrist frames
    clear of the table (the ground plane) and the tool clear of the bolt of `cfg`'s scene."""
    bolt = cfg.scene.bolt_position
    bolt_top = bolt[2] + cfg.nut_bolt.thread_top
    for row in q:
        frames = link_frames(cfg.robot, row)
        flange = frames[-1]
        tcp = flange[:3, 3] + cfg.gripper.tcp_offset * flange[:3, 2]
        heights = [tcp[2]] + [f[2, 3] for f in frames[1:]]
        if min(heights) < TABLE_CLEARANCE:
            return False
        if tcp[2] < bolt_top + BOLT_CLEARANCE and math.hypot(tcp[0] - bolt[0], tcp[1] - bolt[1]) < BOLT_CLEARANCE:
            return False
    return True


def identification_jacobian(batch: ArmBatch, space: ParamSpace, targets: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Jacobians [C, N, D] of the residual vector in log coordinates at the nominal parameters, for
    C candidate target sequences targets [C, T, 6], each from rest at its starts [C, 6]; batch has
    >= C (D + 1) worlds."""
    C, D = len(targets), space.dim
    points = [space.full(FD_STEP * e) for e in np.vstack([np.zeros(D), np.eye(D)])]
    worlds = batch.particles
    values = [points[i % (D + 1)] for i in range(worlds)]
    batch.set_particles(values)
    owner = np.minimum(np.arange(worlds) // (D + 1), C - 1)  # candidate of each world; spare worlds repeat the last
    q, qd = batch.rollout_targets(targets[owner], starts[owner], np.zeros((worlds, 6)))
    r = residual_vector(q, qd)[: C * (D + 1)].reshape(C, D + 1, -1)
    return np.transpose(r[:, 1:] - r[:, :1], (0, 2, 1)) / FD_STEP


def conditioning(jac: np.ndarray, names: list[str]) -> dict:
    """Condition number, A-optimal criterion, singular values and each parameter's sensitivity
    (RMS residual change per unit log change) and expected error (the square root of its diagonal
    entry of (J^T J)^-1: its error per unit of residual noise); each parameter's most collinear
    partner, and the weakest direction (the right singular vector of the smallest singular value:
    the change of log parameters the log shows least)."""
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    covariance = np.linalg.pinv(jac.T @ jac)
    return {"condition_number": condition_number(s), "expected_squared_error": expected_squared_error(s), "singular_values": s.tolist(),
            "sensitivity": dict(zip(names, np.linalg.norm(jac, axis=0).tolist())), "expected_error": dict(zip(names, np.sqrt(np.diag(covariance)).tolist())),
            "collinearity": collinearity(jac, names), "weakest_direction": dict(zip(names, (vt[-1] * np.sign(vt[-1][np.argmax(np.abs(vt[-1]))])).tolist()))}  # fmt: skip


def collinearity(jac: np.ndarray, names: list[str]) -> dict:
    """For each parameter, the other whose effect on the log looks most alike: the largest |cos|
    between their Jacobian columns (1: the log tells only their combination apart)."""
    unit = jac / np.maximum(np.linalg.norm(jac, axis=0), 1e-300)
    cos = np.abs(unit.T @ unit)
    np.fill_diagonal(cos, 0.0)
    return {name: {"with": names[int(np.argmax(cos[i]))], "abs_cos": float(cos[i].max())} for i, name in enumerate(names)}


def condition_number(s: np.ndarray) -> float:
    """From the Jacobian's singular values s (descending), as each criterion below."""
    return float(s[0] / s[-1])


def inverse_smallest_singular_value(s: np.ndarray) -> float:
    """E-optimal design: the residual change along the least visible parameter direction, inverted."""
    return float(1.0 / s[-1])


def expected_squared_error(s: np.ndarray) -> float:
    """A-optimal design: trace((J^T J)^-1), the summed squared error of the log parameters per unit
    of residual noise. The criterion for a log whose noise has a fixed size in radians (the float32
    floor of a simulated log, an encoder's resolution on a real one): unlike the condition number
    it rewards making every parameter's signal large, not only alike."""
    return float((1.0 / s**2).sum())


CRITERIA = {"a-optimal": expected_squared_error, "condition": condition_number, "min-singular": inverse_smallest_singular_value}


def design(seconds: float = 12.0, seed: int = 0, generations: int = 6, population: int = 8, elite: int = 3, rate: float = 500.0, limits: MotionLimits = MotionLimits(), groups=("stiffness", "friction", "masses"), cfg: SimConfig = SimConfig(), criterion_name: str = "condition", on_generation=None) -> tuple[Excitation, dict]:
    """Search the coefficients and centre that minimise `criterion_name` of the identification Jacobian."""
    if seconds < 2 * RAMP_S + 1:
        raise ValueError(f"--seconds {seconds}: an excitation needs at least {2 * RAMP_S + 1:g} s (two {RAMP_S:g} s ramps and motion between)")
    space = ParamSpace(list(groups), cfg.robot, cfg.gripper)
    criterion = CRITERIA[criterion_name]
    rng = np.random.default_rng(seed)
    shape = (6, HARMONICS, 2)
    falloff = 1.0 / np.arange(1, HARMONICS + 1)[None, :, None]  # like a velocity spectrum that is flat
    mean, std = np.zeros(shape), np.ones(shape) * falloff
    centre_mean, centre_std = np.asarray(CENTRE), np.full(6, CENTRE_RANGE / 2)
    batch = ArmBatch(population * (space.dim + 1), cfg)
    t_sim = sample_times(seconds, 1.0 / cfg.physics_dt)
    best = (math.inf, None, None, None)
    history = []
    for g in range(generations):
        cands, centres, scales, targets = [], [], [], []
        while len(cands) < population:
            c = mean + std * rng.standard_normal(shape)
            centre = np.clip(centre_mean + centre_std * rng.standard_normal(6), np.asarray(CENTRE) - CENTRE_RANGE, np.asarray(CENTRE) + CENTRE_RANGE)
            s = fit_to_limits(c, seconds, rate, limits, centre, cfg)
            if s is None:
                continue
            cands.append(c)
            centres.append(centre)
            scales.append(s)
            targets.append(Excitation(c, s, seconds, centre).joints(t_sim))
        jacs = identification_jacobian(batch, space, np.stack(targets), np.stack(centres))
        scores = np.array([criterion(np.linalg.svd(j, compute_uv=False)) for j in jacs])
        order = np.argsort(scores)
        if scores[order[0]] < best[0]:
            best = (float(scores[order[0]]), cands[order[0]], scales[order[0]], centres[order[0]])
        elites = np.stack([cands[i] for i in order[:elite]])
        mean, std = elites.mean(0), np.maximum(elites.std(0), 0.05 * falloff)
        elite_centres = np.stack([centres[i] for i in order[:elite]])
        centre_mean, centre_std = elite_centres.mean(0), np.maximum(elite_centres.std(0), 0.02)
        history.append({"generation": g, "best": best[0], "generation_median": float(np.median(scores))})
        if on_generation:
            on_generation(history[-1])
    exc = Excitation(best[1], best[2], seconds, best[3])
    return exc, {"history": history, "space": space, "batch": batch, "t_sim": t_sim}
