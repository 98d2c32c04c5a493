"""The GPU measurement plan, in one process: thread-model agreement, then throughput.

1. Torque sweep: each world's nut gets its own constant torque (log-spaced); over `--seconds`
   we measure turns (unwrapped yaw) and rise, for `helix` and `sdf` on the same scene. The
   torque to turn is the smallest torque that turns the nut at least 0.05 turn; rise per turn is
   taken over worlds that turned at least half a turn and stayed on the thread.
2. `warp-nutbolt bench` records for both thread models at several world counts: physics alone,
   the full `env.step` (controller, observation, reward, resets; graph-captured, so capture itself
   proves there is no host synchronisation inside it), and the task's kernels alone.

3. Training throughput: a few PPO iterations of `rt-ir` at `--train-worlds` worlds
   (transitions/s including the update, and the update's share of an iteration).

The sweep stage also plays the scripted grasp cycles (`demo`) in a few worlds: whether a nut held
by the finger pads turns as it should. Candidate flags (`--thread-mesh`, `--contact-gap`, ...)
change the sdf scene for all three stages.

Usage: python benchmarks/gpu_plan.py --out DIR [--worlds 256 1024 4096] [--skip-sweep] [--train-worlds 4096]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import traceback
from pathlib import Path

import numpy as np
import warp as wp

from warp_nutbolt.assets.nut_bolt_mesh import MESH_DETAILS
from warp_nutbolt.config.sim import SDF_CONTACT_MODELS, SimConfig
from warp_nutbolt.evaluation.turn_counter import TurnCounter
from warp_nutbolt.io.atomic_write import write_json_atomic
from warp_nutbolt.sim.bench import run_bench
from warp_nutbolt.sim.simulator import Simulator


@dataclasses.dataclass(frozen=True)
class Candidate:
    """An sdf scene setting under test; None keeps the scene's own."""

    segments_per_turn: int | None = None
    sdf_max_resolution: int | None = None
    contact_gap: float | None = None
    collide_every: int | None = None
    thread_mesh: str | None = None
    contact_model: str | None = None

    def apply(self, cfg: SimConfig) -> SimConfig:
        nut_bolt, sdf = cfg.nut_bolt, cfg.sdf
        if self.segments_per_turn is not None:
            nut_bolt = dataclasses.replace(nut_bolt, segments_per_turn=self.segments_per_turn)
        for name, field in (("sdf_max_resolution", "max_resolution"), ("contact_gap", "contact_gap"), ("thread_mesh", "thread_mesh"), ("contact_model", "contact_model")):
            if getattr(self, name) is not None:
                sdf = dataclasses.replace(sdf, **{field: getattr(self, name)})
        cfg = dataclasses.replace(cfg, nut_bolt=nut_bolt, sdf=sdf)
        if self.collide_every is not None:
            cfg = dataclasses.replace(cfg, collide_every=self.collide_every)
        return cfg


def scene_record(cfg: SimConfig) -> dict:
    """The settings a candidate can change, as the scene ran them."""
    return {
        "segments_per_turn": cfg.nut_bolt.segments_per_turn, "sdf_max_resolution": cfg.sdf.max_resolution,
        "contact_gap": cfg.sdf.contact_gap, "collide_every": cfg.collision_interval, "thread_mesh": cfg.sdf.thread_mesh, "contact_model": cfg.sdf.contact_model,
    }  # fmt: skip


def grasp_check(thread: str, worlds: int, grasps: int, device: str, candidate: Candidate = Candidate()) -> dict:
    """The scripted grasp-turn-release cycles (`demo`): does a nut held by the finger pads turn,
    and rise one pitch per turn, as with the fine mesh (the third fidelity check)?"""
    from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew

    cfg = candidate.apply(SimConfig(worlds=worlds, device=device, thread=thread))
    t0 = time.perf_counter()
    result = ScriptedUnscrew(Simulator(cfg), DemoPlan(grasps=grasps)).run()
    return result | scene_record(cfg) | {"grasps": grasps, "turns_commanded": grasps * 0.5, "wall_s": time.perf_counter() - t0}


def torque_sweep(thread: str, torques: np.ndarray, seconds: float, device: str, candidate: Candidate = Candidate()) -> dict:
    cfg = candidate.apply(SimConfig(worlds=len(torques), device=device, thread=thread))
    sim = Simulator(cfg)
    sim.set_nut_torque(torques)
    start = sim.nut_pose()
    counter = TurnCounter(start)
    steps = int(round(seconds / cfg.policy_dt))
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
        pose = sim.nut_pose()
        counter.update(pose)
    wall = time.perf_counter() - t0
    sim.check_capacity()
    turns = counter.turns
    rise = pose[:, 2] - start[:, 2]
    radial = np.hypot(pose[:, 0], pose[:, 1])
    turned = turns >= 0.05
    on_thread = (turns >= 0.5) & (rise < cfg.nut_bolt.shank_length - cfg.nut_bolt.start_height - 0.002) & (radial < 0.001)
    return {
        "thread": thread,
        **scene_record(cfg),
        "seconds": seconds,
        "wall_s": wall,
        "torques_Nm": torques.tolist(),
        "turns": turns.tolist(),
        "rise_mm": (1000 * rise).tolist(),
        "radial_offset_mm": (1000 * radial).tolist(),
        "torque_to_turn_Nm": float(torques[turned].min()) if turned.any() else None,
        "rise_per_turn_mm": float(np.median(1000 * rise[on_thread] / turns[on_thread])) if on_thread.any() else None,
        "worlds_on_thread_used": int(on_thread.sum()),
        "helix_friction_torque_Nm": float(sim.thread.spec.friction_torque),
    }


def train_throughput(worlds: int, device: str, iterations: int = 4) -> dict:
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.training import make_trainer

    cfg = TrainConfig(variant="rt-ir", device=device, worlds=worlds, iterations=iterations, env_overrides={"episode_length": 700})
    records = make_trainer(cfg, Path(f"/tmp/gpu_train_{worlds}")).run(progress=False)
    steady = records[1:]  # the first iteration compiles and captures
    return {
        "worlds": worlds,
        "rollout_steps": cfg.ppo.rollout_steps,
        "iterations_timed": len(steady),
        "transitions_per_s": float(np.mean([r["transitions_per_s"] for r in steady])),
        "update_fraction": float(np.mean([r["update_fraction"] for r in steady])),
        "records": records,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--worlds", type=int, nargs="+", default=[256, 1024, 4096])
    ap.add_argument("--threads", nargs="+", default=["helix", "sdf"])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--skip-sweep", action="store_true")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--device", default="cuda", help="cpu only to check the script itself")
    ap.add_argument("--sweep-worlds", type=int, default=32)
    ap.add_argument("--train-worlds", type=int, default=4096, help="0 skips the training measurement")
    ap.add_argument("--segments-per-turn", type=int, default=None, help="thread meshes of this many segments per turn (default: the scene's)")
    ap.add_argument("--sdf-max-resolution", type=int, default=None, help="SDF grid resolution (default: the scene's)")
    ap.add_argument("--contact-gap", type=float, default=None, help="the thread meshes' contact gap [m] (default: the scene's)")
    ap.add_argument("--collide-every", type=int, default=None, help="the narrow phase on every k-th physics step (default 1)")
    ap.add_argument("--thread-mesh", choices=MESH_DETAILS, default=None, help="the sdf thread's collision mesh detail (default: the scene's)")
    ap.add_argument("--contact-model", choices=SDF_CONTACT_MODELS, default=None, help="how the thread meshes meet (default: the scene's)")
    ap.add_argument("--grasp-worlds", type=int, default=4, help="worlds of the scripted grasp check (0 skips it)")
    ap.add_argument("--grasps", type=int, default=2, help="grasp cycles of half a turn in the grasp check")
    args = ap.parse_args()
    candidate = Candidate(args.segments_per_turn, args.sdf_max_resolution, args.contact_gap, args.collide_every, args.thread_mesh, args.contact_model)
    wp.init()
    results = {"device_name": wp.get_device(args.device).name, "date": time.strftime("%Y-%m-%d"), "sweeps": [], "grasps": [], "bench": [], "train": None}
    out = args.out / "gpu_results.json"
    torques = np.logspace(-5, -2, args.sweep_worlds)
    stages = []
    if not args.skip_sweep:
        stages.append(("sweeps", lambda thread: torque_sweep(thread, torques, args.seconds, args.device, candidate)))
    if args.grasp_worlds:
        stages.append(("grasps", lambda thread: grasp_check(thread, args.grasp_worlds, args.grasps, args.device, candidate)))
    for key, measure in stages:
        for thread in args.threads:
            try:
                results[key].append(measure(thread))
            except Exception as err:  # keep measuring the rest; the error goes into the record
                traceback.print_exc()
                results[key].append({"thread": thread, "error": repr(err)})
            write_json_atomic(out, results)
    for thread in args.threads:
        for worlds in args.worlds:
            try:
                cfg = candidate.apply(SimConfig(worlds=worlds, device=args.device, thread=thread))
                r = run_bench(cfg, steps=args.steps, warmup=3) | scene_record(cfg)
            except Exception as err:
                traceback.print_exc()
                r = {"thread": thread, "worlds": worlds, "error": repr(err)}
            results["bench"].append(r)
            write_json_atomic(out, results)
            print(json.dumps(r), flush=True)
    if args.train_worlds:
        try:
            results["train"] = train_throughput(args.train_worlds, args.device)
        except Exception as err:
            traceback.print_exc()
            results["train"] = {"worlds": args.train_worlds, "error": repr(err)}
        write_json_atomic(out, results)
    print(f"\ncard: {results['device_name']}  date: {results['date']}")
    tr = results["train"]
    if tr:
        print(f"train rt-ir {tr['worlds']} worlds: {tr.get('transitions_per_s', 0):,.0f} transitions/s, update share {tr.get('update_fraction')}, error {tr.get('error')}")
    for s in results["sweeps"]:
        print(f"sweep {s['thread']:5s}: torque to turn {s.get('torque_to_turn_Nm')}, rise/turn {s.get('rise_per_turn_mm')} mm, error {s.get('error')}")
    for g in results["grasps"]:
        print(f"grasp {g['thread']:5s}: turns {g.get('turns')} of {g.get('turns_commanded')}, rise/turn {g.get('rise_per_turn_mm')} mm, per world {g.get('turns_per_world')}, error {g.get('error')}")
    print(f"{'thread':6s} {'worlds':>6s} {'policy steps/s':>15s} {'physics steps/s':>16s} {'env steps/s':>12s} {'task kern %':>11s} {'peak MiB':>9s}")
    for r in results["bench"]:
        if "error" in r:
            print(f"{r['thread']:6s} {r['worlds']:6d}  error {r['error'][:80]}")
            continue
        mem = (r["peak_device_memory_bytes"] or 0) / 2**20
        env_rate = r.get("env_steps_per_s", float("nan"))
        kern = 100 * r.get("task_kernels_fraction_of_env_step", float("nan"))
        print(f"{r['thread']:6s} {r['worlds']:6d} {r['policy_steps_per_s']:15,.0f} {r['physics_steps_per_s']:16,.0f} {env_rate:12,.0f} {kern:11.2f} {mem:9.0f}")


if __name__ == "__main__":
    main()
