"""Does a weld between a finger and the held nut stop the nut's creep along the tool axis?

The probe behind docs/grip.md's "A weld beside the pads does not stop it" and the stiction weld
(`gripper.stiction`, sim/grip_stiction.py). It builds grip_hold's held-nut scene with one extra
MuJoCo weld equality per world between the +y finger and the nut (Newton's
`add_equality_weld`), off; after the lift it runs four ways: no weld; the weld switched on at
the two bodies' pose of that moment, at MuJoCo's default weld softness, beside the pads'
friction; the same weld with the friction of the pads and nut taken down to 1e-4; and that with
the weld as hard as the step allows (time constant 2 steps, impedance 0.9999). Then `--steps`
policy steps of rotation noise, as grip_hold gives them. Per world it reports how far the nut
moved along the tool axis against the housing and in the finger's frame, and the mean force
along the tool axis on the nut from the pads, split into the part along each contact's normal
and the friction part, read after every physics step.

    python experiments/grip_weld.py --out experiments/results/grip_weld.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import newton.solvers
import numpy as np
import torch
import warp as wp
from grip_hold import (  # beside this script
    after_each_physics_step,
    held_nut_env,
    hold_and_lift_actions,
    nut_along_tool_axis,
    tool_axes,
)

import warp_nutbolt.sim.scene as scene_module
from warp_nutbolt.sim.grip_stiction import MJ_WELD, harden_weld


def scene_with_finger_welds():
    """Make build_world add a weld, off, from the +y finger to the nut in every world."""
    build_world = scene_module.build_world

    def with_weld(cfg, nut, meshes, nut_yaw):
        builder, layout = build_world(cfg, nut, meshes, nut_yaw)
        newton.solvers.mujoco.add_equality_weld(builder, layout.gripper.fingers[0], layout.nut_body, relpose=wp.transform_identity(), enabled=False, label="finger_nut_weld")
        return builder, layout

    scene_module.build_world = with_weld


def weld_where_it_is(sim, finger: np.ndarray, nut: np.ndarray) -> None:
    """Switch each world's finger-nut weld on, holding the nut where it is in the finger's frame."""
    solver = sim.solver
    weld = int(np.flatnonzero(solver.mjw_model.eq_type.numpy() == MJ_WELD)[0])  # the one weld on the finger
    body_q = sim.state_0.body_q.numpy()
    eq_data = solver.mjw_model.eq_data.numpy()
    for w in range(sim.cfg.worlds):
        f = wp.transform(wp.vec3(*body_q[finger[w], :3]), wp.quat(*body_q[finger[w], 3:7]))
        n = wp.transform(wp.vec3(*body_q[nut[w], :3]), wp.quat(*body_q[nut[w], 3:7]))
        rel = wp.transform_multiply(wp.transform_inverse(f), n)
        # MuJoCo's weld data: anchor on the second body, its pose in the first body (quaternion w first), torque scale.
        eq_data[w, weld, 0:3] = 0.0
        eq_data[w, weld, 3:6] = [rel.p[0], rel.p[1], rel.p[2]]
        eq_data[w, weld, 6:10] = [rel.q[3], rel.q[0], rel.q[1], rel.q[2]]
        eq_data[w, weld, 10] = 1.0
    solver.mjw_model.eq_data.assign(eq_data)
    active = solver.mjw_data.eq_active.numpy()
    active[:, weld] = True
    solver.mjw_data.eq_active.assign(active)


def harden_the_weld(sim) -> None:
    """Make the finger's weld as stiff as the stiction weld is (sim/grip_stiction.harden_weld)."""
    weld = int(np.flatnonzero(sim.solver.mjw_model.eq_type.numpy() == MJ_WELD)[0])
    harden_weld(sim.solver.mjw_model, weld, sim.cfg.physics_dt)


def take_friction_off_the_grip(sim, shapes: set[int]) -> None:
    """Give these shapes (the pads and the nut) a friction coefficient of 1e-4 from now on: the
    contact takes the larger of its two geoms' coefficients, so both sides must go, and MuJoCo's
    elliptic cone wants a coefficient above zero."""
    mu = sim.model.shape_material_mu.numpy()
    mu[sorted(shapes)] = 1e-4
    sim.model.shape_material_mu.assign(mu)
    sim.solver.notify_model_changed(newton.ModelFlags.SHAPE_PROPERTIES)


def nut_in_finger_frame(sim, finger: np.ndarray, nut: np.ndarray) -> np.ndarray:
    """Each world's nut position in its +y finger's frame [m]: what a weld holds still."""
    body_q = sim.state_0.body_q.numpy()
    out = np.zeros((len(finger), 3))
    for w in range(len(finger)):
        f = wp.transform(wp.vec3(*body_q[finger[w], :3]), wp.quat(*body_q[finger[w], 3:7]))
        out[w] = np.array(wp.transform_point(wp.transform_inverse(f), wp.vec3(*body_q[nut[w], :3])))
    return out


def probe(weld: bool, frictionless_grip: bool, hard_weld: bool, worlds: int, steps: int, noise: float, physics_dt: float, seed: int) -> dict:
    env = held_nut_env(physics_dt, worlds, steps + 20, seed, "cpu", graph_capture=False, integrator="discrete", controller={"hold_pose": True})
    sim, scene = env.sim, env.sim.scene
    nut = scene.body_index(scene.layout.nut_body)
    finger = scene.body_index(scene.layout.gripper.fingers[0])
    nut_shape = {int(s): w for w, s in enumerate(scene.shape_index(scene.layout.nut_shape))}
    pads = {int(i) for s in scene.layout.gripper.finger_shapes for i in scene.shape_index(s)}
    env.reset()
    hold_action, lift = hold_and_lift_actions(worlds)
    for _ in range(10):
        env.step(lift)
    if weld:
        weld_where_it_is(sim, finger, nut)
    if hard_weld:
        harden_the_weld(sim)
    if frictionless_grip:
        take_friction_off_the_grip(sim, pads | set(nut_shape))
    in_finger_start = nut_in_finger_frame(sim, finger, nut)
    along_normal = np.zeros(worlds)
    friction = np.zeros(worlds)
    physics_steps = [0]

    def read_pad_forces() -> None:
        c = sim.contacts
        n = int(c.rigid_contact_count.numpy()[0])
        shape0, shape1 = c.rigid_contact_shape0.numpy()[:n], c.rigid_contact_shape1.numpy()[:n]
        normal, force = c.rigid_contact_normal.numpy()[:n], sim.observables.contact_f.numpy()[:n, :3]
        tool_axis = tool_axes(sim).numpy()
        for i in range(n):
            a, b = int(shape0[i]), int(shape1[i])
            if a in pads and b in nut_shape:
                w, on_nut = nut_shape[b], -force[i]  # contact_f is the force on shape 0
            elif b in pads and a in nut_shape:
                w, on_nut = nut_shape[a], force[i]
            else:
                continue
            unit = normal[i] / np.linalg.norm(normal[i])
            normal_part = np.dot(on_nut, unit) * unit
            along_normal[w] += np.dot(normal_part, tool_axis[w])
            friction[w] += np.dot(on_nut - normal_part, tool_axis[w])
        physics_steps[0] += 1

    after_each_physics_step(sim, read_pad_forces)
    start = nut_along_tool_axis(sim)
    g = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        a = hold_action.clone()
        a[:, 3:6] += noise * torch.randn(worlds, 3, generator=g)
        env.step(a.clamp(-1.0, 1.0))
    creep = nut_along_tool_axis(sim) - start
    drift = np.linalg.norm(nut_in_finger_frame(sim, finger, nut) - in_finger_start, axis=1)
    k = physics_steps[0]
    return {
        "weld": weld,
        "frictionless_grip": frictionless_grip,
        "hard_weld": hard_weld,
        "axial_creep_mm": [round(1000.0 * v, 2) for v in creep.tolist()],
        "nut_drift_in_finger_frame_mm": [round(1000.0 * v, 2) for v in drift.tolist()],
        "pad_force_along_tool_axis_n": {"along_normals": (along_normal / k).round(3).tolist(), "friction": (friction / k).round(3).tolist()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=4)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/grip_weld.json"))
    args = ap.parse_args()
    from warp_nutbolt.io.atomic_write import write_json_atomic

    scene_with_finger_welds()
    physics_dt = 1.0 / 120.0
    # No weld; a weld beside the pads' friction; a weld alone, at MuJoCo's default softness and as hard as the step allows.
    runs = ((False, False, False), (True, False, False), (True, True, False), (True, True, True))
    rows = [probe(*run, args.worlds, args.steps, args.noise, physics_dt, args.seed) for run in runs]
    result = {"physics_dt": physics_dt, "integrator": "discrete", "hold_pose": True, "worlds": args.worlds, "steps": args.steps, "noise": args.noise, "seed": args.seed,
              "device": "cpu", "axial_means": "positive away from the flange", "rows": rows}  # fmt: skip
    write_json_atomic(args.out, result)
    for r in rows:
        print(json.dumps(r))
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
