"""`warp-nutbolt excitation`: design an excitation trajectory and write it as a checked trajectory file.

The CSV has the columns every trajectory file has (time, q1-q6, gripper) at `rate`, so
`check-trajectory` checks it and `play-ur` streams it; its JSON sidecar holds the rate and the
limits it was designed within (what the check holds it to), the design (centre, coefficients,
scales), and the identifiability before and after: the condition number, the smallest singular
value and each parameter's sensitivity, for the three-sine excitation `sysid --synthetic` used
before and for this design.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.hardware.check import COLUMNS, TrajectoryError, check_trajectory
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.hardware.sidecar import sidecar_path
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.sysid import excitation as design_module
from warp_nutbolt.sysid.log import JointLog, resample


def write_excitation(out: Path, samples: np.ndarray, rate: float, limits: MotionLimits, meta: dict) -> dict:
    """Check the samples [S, 8] and write the CSV and its sidecar atomically; returns the check's peaks."""
    import dataclasses

    result = check_trajectory(samples, rate, limits)
    if not result.ok:
        raise TrajectoryError(f"refusing to write {out}: the excitation fails its check: {result.violations[0]}")
    body = "\n".join(",".join(f"{x:.17g}" for x in row) for row in samples)
    write_text_atomic(Path(out), ",".join(COLUMNS) + "\n" + body + "\n")
    sidecar = {"rate_hz": rate, "samples": len(samples), "duration_s": float(samples[-1, 0]), "limits": dataclasses.asdict(limits),
               "check": {"ok": True, "violations": [], "peaks": result.peaks}, **meta}  # fmt: skip
    write_text_atomic(sidecar_path(Path(out)), json.dumps(sidecar, indent=2) + "\n")
    return result.peaks


def excitation_log_targets(path: Path, dt: float) -> JointLog:
    """A trajectory file's joint targets resampled to the simulator's step, as a log that starts at
    rest on its first sample (q and qd hold the start state only; a synthetic log fills them)."""
    from warp_nutbolt.hardware.play_ur import load_checked

    data, _, _ = load_checked(path)  # TrajectoryError if it fails its check
    arm = data[:, 1:7]
    return resample(JointLog(time=data[:, 0], target=arm, q=np.repeat(arm[:1], len(arm), axis=0), qd=np.zeros_like(arm)), dt)


def run_excitation(out: Path, seconds: float, seed: int, generations: int, population: int, rate: float, limits: MotionLimits, device: str, criterion: str, progress=print) -> dict:
    cfg = SimConfig(device=device)

    def report_generation(h: dict) -> None:
        progress(f"excitation: generation {h['generation'] + 1}/{generations}, best {criterion} {h['best']:.4g}")

    exc, info = design_module.design(seconds=seconds, seed=seed, generations=generations, population=population, rate=rate, limits=limits,
                                     cfg=cfg, criterion_name=criterion, on_generation=report_generation)
    space, batch, t_sim = info["space"], info["batch"], info["t_sim"]
    from warp_nutbolt.sysid.synthetic import excitation as three_sines

    before_start = np.asarray(cfg.scene.ik_seed)
    _, before = three_sines(t_sim[-1], cfg.physics_dt, before_start)
    jacs = [design_module.identification_jacobian(batch, space, before[None], before_start[None])[0],
            design_module.identification_jacobian(batch, space, exc.joints(t_sim)[None], exc.centre[None])[0]]  # fmt: skip
    report = {name: design_module.conditioning(j, space.names) for name, j in zip(("before", "after"), jacs)}
    t = design_module.sample_times(seconds, rate)
    gripper = np.full((len(t), 1), 2 * cfg.scene.start_finger_opening)  # held still: the Hand-E's mass is what matters
    samples = np.concatenate([t[:, None], exc.joints(t), gripper], axis=1)
    meta = {
        "kind": "excitation",
        "design": {
            "seed": seed, "criterion": criterion, "generations": generations, "population": population, "centre": exc.centre.tolist(),
            "period_s": design_module.PERIOD_S, "harmonics": design_module.HARMONICS, "ramp_s": design_module.RAMP_S,
            "coefficients": exc.coefficients.tolist(), "scale": exc.scale.tolist(), "history": info["history"],
        },
        "identifiability": {
            "parameters": space.names,
            "jacobian": "d(residual vector)/d(log parameter) at the nominal arm, forward differences of 1%",
            "before": {"excitation": "three sines per joint, 0.35 rad, 0.3-1.6 Hz, around the training seed pose (sysid --synthetic until 2026-12-16)", **report["before"]},
            "after": {"excitation": "this file", **report["after"]},
        },
        "gripper_column": "total Hand-E opening [m], held constant",
    }
    peaks = write_excitation(out, samples, rate, limits, meta)
    return {"written_to": str(out), "seconds": seconds, "rate_hz": rate, "condition_number": {k: report[k]["condition_number"] for k in report},
            "expected_squared_error": {k: report[k]["expected_squared_error"] for k in report},
            "smallest_singular_value": {k: report[k]["singular_values"][-1] for k in report}, "peaks": peaks}  # fmt: skip
