"""Does a body resting on a turning table stay put under MuJoCo's friction? The held nut's creep, isolated.

A 30 g box sits 0.25 m from the axis of a heavy table that turns at a constant rate, well inside
its friction cone (omega^2 r = 2.25 m/s^2 against mu g = 9.81 m/s^2): a Coulomb contact holds it
for ever. MuJoCo's friction rows pull the relative *velocity* to zero at the rate b of their
reference acceleration, -b v, with no term for position, so a contact point that accelerates
(here the table's centripetal omega^2 r) leaves the box slipping at about omega^2 r / b, and what
slid is never undone. With solref's time constant tc, b = 2 / (dmax tc), and MuJoCo raises a tc
below two physics steps to 2h (outside its discrete integrator), so b is at most 1 / (dmax h):
the creep then falls with the step. The run measures the box's radial creep [mm/s] per
integrator, physics step and setting, beside that closed form (none for discrete, which bounds
b its own way).
Plain C MuJoCo (the `mujoco` package MuJoCo-Warp depends on); a few seconds on a CPU.

    python experiments/turntable_creep.py --out experiments/results/turntable_creep.json

docs/grip.md ("Found: the held nut creeps") reads it beside the gripper's measurements.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np

SCENE = """
<mujoco>
  <option timestep="{h}" integrator="{integrator}" cone="elliptic" impratio="{impratio}" gravity="0 0 {gravity}" noslip_iterations="{noslip}"/>
  <default><geom friction="1" solimp="0.99 0.999 0.0005" solref="{timeconst} 1"/></default>
  <worldbody>
    <body name="table">
      <joint name="spin" type="hinge" axis="0 0 1" armature="1e4"/>
      <geom type="cylinder" size="0.5 0.02" pos="0 0 -0.02" mass="1000"/>
    </body>
    <body name="box" pos="{radius} 0 0.01">
      <freejoint/>
      <geom type="box" size="0.01 0.01 0.01" mass="0.03"/>
    </body>
  </worldbody>
</mujoco>"""

DMAX = 0.999
"""solimp's dmax above, which b divides by."""


def radial_creep(
    h: float, integrator: str, omega: float = 3.0, radius: float = 0.25, impratio: float = 1.0, gravity: float = -9.81, timeconst: float = 0.02, noslip: int = 0
) -> float:
    """Mean outward speed of the box [m/s] over 2 s, after 0.5 s of settling into the table's turn."""
    model = mujoco.MjModel.from_xml_string(SCENE.format(h=h, integrator=integrator, impratio=impratio, gravity=gravity, timeconst=timeconst, radius=radius, noslip=noslip))
    data = mujoco.MjData(model)
    data.qvel[0] = omega  # the table; the armature keeps it turning at this rate
    data.qvel[1:4] = [0.0, omega * radius, 0.0]  # the box moving with it
    data.qvel[6] = omega
    for _ in range(round(0.5 / h)):
        mujoco.mj_step(model, data)
    start = np.linalg.norm(data.qpos[1:3])
    seconds = 2.0
    for _ in range(round(seconds / h)):
        mujoco.mj_step(model, data)
    return float((np.linalg.norm(data.qpos[1:3]) - start) / seconds)


def closed_form(h: float, omega: float = 3.0, radius: float = 0.25, timeconst: float = 0.02, **_) -> float:
    """omega^2 r / b, b = 2 / (dmax max(tc, 2h)): the slip that velocity-level friction leaves [m/s]."""
    return omega**2 * radius * DMAX * max(timeconst, 2.0 * h) / 2.0


CASES = {
    "defaults": {},
    "impratio 10": {"impratio": 10.0},
    "impratio 100": {"impratio": 100.0},
    "gravity x10 (ten times the normal force)": {"gravity": -98.1},
    "half the turning rate": {"omega": 1.5},
    "friction time constant 0.005 s": {"timeconst": 0.005},
    "friction time constant 0.0001 s (raised to 2h)": {"timeconst": 0.0001},
    "10 no-slip iterations (MuJoCo's friction post-solve)": {"noslip": 10},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/results/turntable_creep.json"))
    args = ap.parse_args()
    from warp_nutbolt.io.atomic_write import write_json_atomic

    rows = []
    for name, setting in CASES.items():
        integrators = ("RK4", "implicitfast", "discrete") if setting.get("timeconst") == 0.0001 else ("RK4", "implicitfast")
        for integrator in integrators:
            # A 0.005 s time constant needs h <= tc / 2; the raised one is shown at three steps.
            steps = {0.005: (1 / 480,), 0.0001: (1 / 120, 1 / 240, 1 / 480)}.get(setting.get("timeconst"), (1 / 120, 1 / 480))
            for h in steps:
                creep = radial_creep(h, integrator, **setting)
                expected = None if integrator == "discrete" else round(1000 * closed_form(h, **setting), 3)
                rows.append({"case": name, "integrator": integrator, "physics_dt": h, "creep_mm_per_s": round(1000 * creep, 3), "closed_form_mm_per_s": expected})
                print(f"{name:46s} {integrator:12s} 1/{round(1 / h)} s: {rows[-1]['creep_mm_per_s']:8.3f} mm/s (omega^2 r / b = {expected})")
    write_json_atomic(args.out, {"box_mass_kg": 0.03, "friction": 1.0, "dmax": DMAX, "closed_form": "omega^2 r dmax max(tc, 2 h) / 2", "rows": rows})
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
