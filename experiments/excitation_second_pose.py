"""Would a second pose family make the link masses identifiable? (docs/sysid.md)

The default excitation's series (docs/results/sysid/excitation-first-pose/excitation.json) around
its own centre and around three other centres (wrist joint 4 or 5 turned a quarter turn, elbow
lowered and shoulder raised), each scaled to the bounds and the clearances again; then the
identification Jacobians of pairs and of all four stacked, as one log of several segments would
give them. Writes each one's condition number, sensitivities and collinearity.

    python experiments/excitation_second_pose.py --out docs/results/sysid/excitation-second-pose/second_pose.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.hardware.limits import MotionLimits
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.sysid import excitation as ex
from warp_nutbolt.sysid.arm_batch import ArmBatch
from warp_nutbolt.sysid.params import ParamSpace

SHIFTS = {
    "base": (0, 0, 0, 0, 0, 0),
    "wrist4+pi/2": (0, 0, 0, math.pi / 2, 0, 0),
    "wrist5+pi/2": (0, 0, 0, 0, math.pi / 2, 0),
    "elbow-0.5,shoulder+0.3": (0, 0.3, -0.5, 0, 0, 0),
}
"""Centre offsets from the design's own centre [rad]."""


def summary(jac: np.ndarray, names: list[str]) -> dict:
    r = ex.conditioning(jac, names)
    return {"condition_number": r["condition_number"], "sensitivity": r["sensitivity"], "collinearity": r["collinearity"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", default="docs/results/sysid/excitation-first-pose/excitation.json", help="an excitation sidecar")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    design = json.loads(Path(args.design).read_text())["design"]
    cfg = SimConfig()
    space = ParamSpace(["stiffness", "friction", "masses"], cfg.robot, cfg.gripper)
    coefficients, seconds = np.asarray(design["coefficients"]), 12.0
    t_sim = ex.sample_times(seconds, 1.0 / cfg.physics_dt)
    targets, starts, names = [], [], []
    for name, shift in SHIFTS.items():
        centre = np.asarray(design["centre"]) + np.asarray(shift)
        scale = ex.fit_to_limits(coefficients, seconds, 500.0, MotionLimits(), centre, cfg)
        if scale is None:
            print(f"{name}: no scale keeps it within the bounds and clear")
            continue
        targets.append(ex.Excitation(coefficients, scale, seconds, centre).joints(t_sim))
        starts.append(centre)
        names.append(name)
    jacs = ex.identification_jacobian(ArmBatch(len(targets) * (space.dim + 1), cfg), space, np.stack(targets), np.stack(starts))
    cases = {name: jac for name, jac in zip(names, jacs)}
    cases.update({f"base + {name}": np.vstack([jacs[0], jac]) for name, jac in zip(names[1:], jacs[1:])})
    cases["all"] = np.vstack(list(jacs))
    out = {name: summary(jac, space.names) for name, jac in cases.items()}
    for name, r in out.items():
        masses = " ".join(f"{k[5:]}~{v['with'].removeprefix('mass_')} {v['abs_cos']:.2f}" for k, v in r["collinearity"].items() if k.startswith("mass"))
        print(f"{name:32s} cond {r['condition_number']:7.1f}  {masses}")
    record = {"design": args.design, "centres": {n: c.tolist() for n, c in zip(names, starts)}, "jacobians": out}
    write_text_atomic(args.out, json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
