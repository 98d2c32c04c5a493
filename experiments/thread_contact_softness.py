"""How far does the sdf thread's contact let the nut sink under a load? MuJoCo's soft contact, in
the sdf scene's own parameters, against its closed form.

The sdf thread holds the nut through Newton's mesh contacts, which MuJoCo-Warp solves as soft
constraints: under a steady load a contact settles at a depth r where its reference acceleration
balances the load (MuJoCo's "Solver parameters"):

    r = (1 - d(r)) * a0 * dmax^2 * timeconst^2 * dampratio^2 / d(r)^2

with d(r) the impedance `solimp` gives at depth r and a0 the acceleration the load would give the
nut unopposed. The nut and the bolt get their solref (timeconst, dampratio) from Newton's default
shape stiffness and damping, and MuJoCo mixes the two geoms' solimp half and half; the nut's
mesh carries `gripper.grip_solimp` (Simulator._stiffen_grip_contacts), the bolt MuJoCo's default.
An M16x2 thread is 1.08 mm deep with a crest 0.25 mm wide (P/8), so a flank pressed in more than
that no longer has the other flank behind it.

Newton's SDF contact needs CUDA, so this measures the same contact model on the CPU with a
sphere of the nut's mass resting on a plane (friction 0.001, nothing pulls it sideways): one
contact whose unopposed acceleration is exactly the gravity set (a0), at the scene's physics
step and integrator. Per
solimp pair and load it reports the settled depth next to the closed form, and the load in
newtons (nut mass x a0) at which the depth reaches the crest's width.

    python experiments/thread_contact_softness.py --out experiments/results/thread_contact_softness.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import newton
import numpy as np
import warp as wp

from warp_nutbolt.assets.thread_profile import CREST_END, CREST_START
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.io.atomic_write import write_json_atomic
from warp_nutbolt.sim.scene import nut_mass_properties

MUJOCO_DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
"""MuJoCo's default geom solimp (dmin, dmax, width, midpoint, power), which the bolt's geom keeps."""


def bisect(f, lo: float, hi: float) -> float:
    """The root of a function increasing from f(lo) < 0 to f(hi) > 0, to float precision."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def impedance(r: float, solimp) -> float:
    """MuJoCo's d(r) for a depth r >= 0 (engine_core_constraint.c, getimpedance)."""
    dmin, dmax, width, mid, power = solimp
    if r >= width:
        return dmax
    x = r / width
    if x <= mid:
        y = x**power / mid ** (power - 1.0)
    else:
        y = 1.0 - (1.0 - x) ** power / (1.0 - mid) ** (power - 1.0)
    return dmin + y * (dmax - dmin)


def settled_depth(a0: float, solimp, timeconst: float, dampratio: float) -> float:
    """The depth where the reference acceleration balances a0 (the closed form above, solved for r)."""
    dmax = solimp[1]

    def residual(r):
        d = impedance(r, solimp)
        return r * d * d - (1.0 - d) * a0 * (dmax * timeconst * dampratio) ** 2

    return bisect(residual, 0.0, 1.0)


def mixed(a, b) -> tuple[float, ...]:
    """The solimp MuJoCo gives a contact between two geoms of equal priority and solmix."""
    return tuple(0.5 * (x + y) for x, y in zip(a, b))


def simulate_depth(a0: float, solimp, mass: float, cfg: SimConfig, seconds: float, sphere_solimp=None) -> float:
    """Settled depth [m] of a sphere of `mass` on a plane under gravity a0, both
    geoms given `solimp`, Newton's default shape stiffness and damping (the thread's). With
    `sphere_solimp` the sphere gets that instead and the plane priority, as `sdf.thread_solimp`
    gives the bolt over the nut: the contact should then take the plane's alone."""
    radius = 0.01
    builder = newton.ModelBuilder(gravity=(0.0, 0.0, -a0))
    shape = newton.ModelBuilder.ShapeConfig(mu=1e-3, mu_torsional=0.0, mu_rolling=0.0, gap=cfg.sdf.contact_gap)
    builder.add_ground_plane(cfg=shape)
    body = builder.add_body(xform=wp.transform((0.0, 0.0, radius), wp.quat_identity()))
    builder.add_shape_sphere(body, radius=radius, cfg=newton.ModelBuilder.ShapeConfig(density=mass / (4.0 / 3.0 * math.pi * radius**3), mu=1e-3, mu_torsional=0.0, mu_rolling=0.0, gap=cfg.sdf.contact_gap))
    model = builder.finalize(device="cpu")
    solver = newton.solvers.SolverMuJoCo(model, use_mujoco_contacts=False, solver="newton", integrator=cfg.integrator, cone="elliptic", impratio=cfg.impratio, nconmax=8, njmax=32)
    m = solver.mjw_model
    geom_solimp = m.geom_solimp.numpy()
    geom_solimp[:] = solimp
    if sphere_solimp is not None:
        sphere = m.geom_bodyid.numpy() > 0
        geom_solimp[:, sphere] = sphere_solimp
        m.geom_priority.assign(np.where(sphere, 0, 1).astype(np.int32))
    m.geom_solimp.assign(geom_solimp)
    pipeline = newton.CollisionPipeline(model, broad_phase="nxn")
    contacts = pipeline.contacts()
    s0, s1, control = model.state(), model.state(), model.control()
    dt = cfg.physics_dt
    for _ in range(int(round(seconds / dt))):
        pipeline.collide(s0, contacts)
        solver.step(s0, s1, control, contacts, dt)
        s0, s1 = s1, s0
    return radius - float(s0.body_q.numpy()[0, 2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", type=float, nargs="+", default=[9.81, 30.0, 100.0, 300.0, 1000.0], help="unopposed accelerations a0 [m/s^2]")
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated time to settle")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()

    cfg = SimConfig()  # the sdf defaults share its step, integrator and contact gap; sdf needs CUDA to build
    mass = nut_mass_properties(cfg.nut_bolt).mass
    # Newton's convert_solref of its default shape ke, kd: timeconst 2/kd, dampratio kd/2 sqrt(1/ke).
    shape = newton.ModelBuilder.ShapeConfig()
    timeconst, dampratio = 2.0 / shape.kd, 0.5 * shape.kd / math.sqrt(shape.ke)
    crest = (1.0 - CREST_START + CREST_END) * cfg.nut_bolt.pitch  # the basic profile's crest flat, P/8
    grip = tuple(cfg.gripper.grip_solimp)
    pairs = {
        "nut mesh (grip_solimp) on bolt (MuJoCo default): the sdf defaults": mixed(grip, MUJOCO_DEFAULT_SOLIMP),
        "both MuJoCo default: sdf.grip_shape=prism": MUJOCO_DEFAULT_SOLIMP,
        "both grip_solimp": grip,
        "both (0.999, 0.9999, 0.0005)": (0.999, 0.9999, 0.0005, 0.5, 2.0),
    }
    rows = []
    for name, solimp in pairs.items():
        for a0 in args.loads:
            rows.append({
                "pair": name, "solimp": list(solimp), "a0_m_s2": a0, "load_N": mass * a0,
                "depth_mm": 1e3 * simulate_depth(a0, solimp, mass, cfg, args.seconds),
                "closed_form_mm": 1e3 * settled_depth(a0, solimp, timeconst, dampratio),
            })  # fmt: skip
            print(f"{name:70s} a0 {a0:7.1f}  load {mass * a0:6.2f} N  depth {rows[-1]['depth_mm']:.4f} mm  closed form {rows[-1]['closed_form_mm']:.4f} mm")
    crest_loads = {name: mass * bisect(lambda a: settled_depth(a, s, timeconst, dampratio) - crest, 1e-3, 1e7) for name, s in pairs.items()}
    result = {
        "physics_dt": cfg.physics_dt, "integrator": cfg.integrator, "nut_mass_kg": mass, "solref": [timeconst, dampratio],
        "thread_crest_width_mm": 1e3 * crest, "load_N_to_press_a_crest_width": crest_loads, "rows": rows,
        "max_relative_error": float(max(abs(r["depth_mm"] - r["closed_form_mm"]) / r["closed_form_mm"] for r in rows)),
    }  # fmt: skip
    write_json_atomic(args.out, result)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    main()
