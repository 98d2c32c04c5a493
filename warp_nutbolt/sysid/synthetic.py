"""A synthetic joint log from known parameters: what `sysid --synthetic` identifies back."""

from __future__ import annotations

import numpy as np

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sysid.arm_batch import ArmBatch
from warp_nutbolt.sysid.log import JointLog
from warp_nutbolt.sysid.params import ParamSpace

TRUE_FACTORS = {"stiffness_j1-3": 0.7, "stiffness_j4-6": 1.4, "friction_j1-3": 1.5, "friction_j4-6": 0.6,
                "mass_link1": 1.1, "mass_link2": 0.85, "mass_link3": 1.2, "mass_link4": 0.9, "mass_link5": 1.15, "mass_link6": 0.8, "mass_gripper": 1.25}  # fmt: skip
"""Truth = nominal x these factors: every parameter off its nominal, within the search range."""


def excitation(seconds: float, dt: float, start: np.ndarray, amplitude: float = 0.35, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Commanded targets [T, 6]: a sum of three sines per joint around `start`, from rest."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds + 1e-9, dt)
    freq = rng.uniform(0.3, 1.6, size=(3, 6))
    phase = rng.uniform(0, 2 * np.pi, size=(3, 6))
    wave = sum(np.sin(2 * np.pi * freq[i] * t[:, None] + phase[i]) - np.sin(phase[i]) for i in range(3)) / 3
    ramp = np.clip(t / 0.5, 0, 1)[:, None]  # ease in, so the log starts at rest
    return t, start[None] + amplitude * ramp * wave


def synthetic_log(groups: list[str], seconds: float = 3.0, cfg: SimConfig = SimConfig(), seed: int = 0, commanded: JointLog | None = None) -> tuple[JointLog, dict]:
    """Simulate the arm with the true parameters (the `groups` off nominal by TRUE_FACTORS, the
    rest nominal) tracking `commanded`'s targets from rest at its first state (default: three
    sines per joint for `seconds`); returns the log and the truth by name."""
    space = ParamSpace(groups, cfg.robot, cfg.gripper)
    truth = dict(space.nominal_all)
    truth.update({n: space.nominal_all[n] * TRUE_FACTORS[n] for n in space.names})
    batch = ArmBatch(1, cfg)
    batch.set_particles([truth])
    if commanded is None:
        start = np.asarray(cfg.scene.ik_seed)
        t, target = excitation(seconds, cfg.physics_dt, start, seed=seed)
        commanded = JointLog(time=t, target=target, q=np.repeat(start[None], len(t), axis=0), qd=np.zeros_like(target))
    q, qd = batch.rollout(commanded)
    return JointLog(time=commanded.time, target=commanded.target, q=q[0], qd=qd[0]), truth
