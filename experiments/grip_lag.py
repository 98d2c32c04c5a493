"""How far a held nut moves against the fingers while the tool only lifts it, per physics step size.

Starts as grip_hold.py does (its `held_nut_env`: the expert's states just after separation, the
nut gripped at A_g = -0.5) and lifts the nut for `--steps` policy steps at the expert's 1.5 mm per step, no
rotation. After every physics step it reads the nut's centre in the gripper housing's frame and
reports, over the second half of the lift (past the start's settling), the peak-to-peak motion
along the tool axis and across the squeeze. A rigid grip would move the nut not at all; a
simulated one moves it by what the contact lets slip or sink between two physics steps.

    python experiments/grip_lag.py --physics-dt 1/120 1/240 1/480 --out experiments/results/grip_lag.json
"""

from __future__ import annotations

import argparse
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import warp as wp
from grip_hold import POLICY_DT, after_each_physics_step, held_nut_env, hold_and_lift_actions  # beside this script


def nut_in_housing(sim) -> np.ndarray:
    """Each world's nut centre in its gripper housing's frame [m], shape (worlds, 3)."""
    body_q = sim.state_0.body_q.numpy()
    housing = body_q[sim.scene.body_index(sim.scene.layout.gripper.housing)]
    nut = body_q[sim.indices.nut_body.numpy()]
    return np.stack([np.array(wp.quat_rotate_inv(wp.quat(*h[3:]), wp.vec3(*(n[:3] - h[:3])))) for h, n in zip(housing, nut)])


def lag(physics_dt: float, worlds: int, steps: int, seed: int, speculative_contacts: bool) -> dict:
    substeps = round(POLICY_DT / physics_dt)
    # Eager physics steps (no captured graph), so that each one can be read.
    env = held_nut_env(physics_dt, worlds, steps + 5, seed, speculative_contacts=speculative_contacts, graph_capture=False)
    sim = env.sim
    track = []
    after_each_physics_step(sim, lambda: track.append(nut_in_housing(sim)))
    env.reset()
    track.clear()
    _, lift = hold_and_lift_actions(worlds)
    for _ in range(steps):
        env.step(lift)
    late = np.stack(track[len(track) // 2 :])  # [physics steps, worlds, 3]
    span = 1000.0 * (late.max(axis=0) - late.min(axis=0))
    return {
        "physics_dt": physics_dt,
        "substeps": substeps,
        "along_tool_axis_mm": [round(float(x), 4) for x in span[:, 2]],
        "across_squeeze_mm": [round(float(x), 4) for x in span[:, 1]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--physics-dt", nargs="+", type=lambda s: float(Fraction(s)), default=[1 / 120, 1 / 240, 1 / 480], help="physics steps [s]")
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=10, help="policy steps of lift")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-speculative-contacts", dest="speculative_contacts", action="store_false",
                    help="SimConfig.speculative_contacts off (without them the lift at 1/120 s already loses the grip, docs/grip.md)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("experiments/results/grip_lag.json"))
    args = ap.parse_args()
    from warp_nutbolt.io.atomic_write import write_json_atomic

    rows = [lag(dt, args.worlds, args.steps, args.seed, args.speculative_contacts) for dt in args.physics_dt]
    result = {
        "worlds": args.worlds, "lift_steps": args.steps, "seed": args.seed, "speculative_contacts": args.speculative_contacts,
        "span_means": "peak-to-peak of the nut centre in the housing frame over the lift's second half", "rows": rows,
    }  # fmt: skip
    write_json_atomic(args.out, result)
    for r in rows:
        print(f"dt 1/{round(1 / r['physics_dt'])} s: along the tool axis {max(r['along_tool_axis_mm']):.3f} mm, "
              f"across the squeeze up to {max(r['across_squeeze_mm']):.3f} mm")  # fmt: skip
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
