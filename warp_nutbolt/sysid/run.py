"""`warp-nutbolt sysid`: identify the arm's parameters from a joint log and write the results.

DIR/identified.json holds the simulator's `robot` (UR5eParams) and `gripper` (HandEParams) as
dicts (load them with `load_identified`), the searched values by name, the cost before and
after, and for synthetic logs the truth; DIR/cost_history.json the best cost per iteration;
DIR/fig2.png recorded vs simulated joint positions and velocities, nominal and identified.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from warp_nutbolt.config.from_dict import config_from_dict
from warp_nutbolt.config.sim import HandEParams, SimConfig, UR5eParams
from warp_nutbolt.io.atomic_write import atomic_file, write_text_atomic
from warp_nutbolt.sysid.arm_batch import ArmBatch
from warp_nutbolt.sysid.levenberg_marquardt import levenberg_marquardt
from warp_nutbolt.sysid.log import JointLog, read_log, resample, write_log
from warp_nutbolt.sysid.params import ParamSpace
from warp_nutbolt.sysid.pso import particle_swarm


def load_identified(path: Path) -> tuple[UR5eParams, HandEParams]:
    """The identified parameters, ready for `SimConfig(robot=..., gripper=...)`."""
    d = json.loads(Path(path).read_text())
    return config_from_dict(UR5eParams, d["robot"]), config_from_dict(HandEParams, d["gripper"])


def identify(log: JointLog, groups: list[str], particles: int, iterations: int, out: Path, device: str = "cpu", seed: int = 0, truth: dict | None = None, method: str = "pso+lm", lm_iterations: int = 10) -> dict:
    cfg = SimConfig(device=device)
    log = resample(log, cfg.physics_dt)
    space = ParamSpace(groups, cfg.robot, cfg.gripper)
    worlds = max(particles, 2 * space.dim + 1) if "lm" in method else particles
    batch = ArmBatch(worlds, cfg)

    def residuals(x: np.ndarray) -> np.ndarray:
        pad = np.zeros((worlds, space.dim))
        pad[: len(x)] = x
        batch.set_particles([space.full(p) for p in pad])
        return batch.residuals(log)[: len(x)]

    def cost(x: np.ndarray) -> np.ndarray:
        r = residuals(x)
        return np.einsum("pn,pn->p", r, r)

    x0 = np.zeros(space.dim)
    result = {"method": method, "groups": groups, "particles": particles, "log_seconds": float(log.time[-1])}
    nominal_cost = float(cost(x0[None])[0])
    runs = {}
    out = Path(out)

    def progress(r: dict) -> None:  # the best so far, for a run that is cut off (or watched)
        state = {"iterations_done": r["iterations"], "iterations": iterations, "cost": r["cost"], "nominal_cost": nominal_cost,
                 "wall_s": r["wall_s"], "values": dict(zip(space.names, space.values(r["x"]).tolist()))}  # fmt: skip
        write_text_atomic(out / "progress.json", json.dumps(state, indent=2) + "\n")
        print(f"sysid: iteration {r['iterations']}/{iterations}, best cost {r['cost']:.4g} ({r['wall_s']:.0f} s)", flush=True)

    if method in ("pso", "both", "pso+lm"):
        runs["pso"] = particle_swarm(cost, space.dim, space.bound, particles, iterations, seed=seed, x0=x0, on_iteration=progress)
    if method in ("lm", "pso+lm"):
        # From the swarm's best and from the nominal arm: on a log that does not resolve every
        # mass the swarm's best can sit in another valley than the nominal start leads to
        # (docs/sysid.md); the lower cost wins.
        starts = {"lm": x0} if method == "lm" else {"lm": runs["pso"]["x"], "lm_from_nominal": x0}
        for name, start in starts.items():

            def lm_progress(r: dict, name=name) -> None:
                print(f"sysid: Levenberg-Marquardt ({name}) iteration {r['iterations']}/{lm_iterations}, cost {r['cost']:.4g} ({r['wall_s']:.0f} s)", flush=True)

            lm = levenberg_marquardt(residuals, start, space.bound, worlds, lm_iterations, on_iteration=lm_progress)
            lm.pop("jacobian")
            runs[name] = lm
    if method in ("gradient", "both"):
        if groups != ["stiffness"]:
            raise ValueError("--method gradient refines the stiffness groups only (--params stiffness): see docs/sysid.md")
        from warp_nutbolt.sysid.gradient import FeatherstoneArm

        g = FeatherstoneArm(cfg).refine(log, x0, iterations=iterations)
        g["cost_featherstone"] = g["cost"]
        g["cost"] = float(cost(g["x"][None])[0])  # the same objective as the swarm's, in the training simulator
        runs["gradient"] = g
    best_name = min(runs, key=lambda k: runs[k]["cost"])
    best = runs[best_name]
    robot, gripper = space.robot_params(best["x"])
    result.update(
        {
            "nominal_cost": nominal_cost,
            "best_method": best_name,
            "identified": dict(zip(space.names, space.values(best["x"]).tolist())),
            "runs": {k: {"cost": r["cost"], "iterations": r["iterations"], "wall_s": r["wall_s"], "values": dict(zip(space.names, space.values(r["x"]).tolist()))} for k, r in runs.items()},
            "robot": dataclasses.asdict(robot),
            "gripper": dataclasses.asdict(gripper),
        }
    )
    if truth is not None:
        result["truth"] = {n: truth[n] for n in space.names}
        result["relative_error"] = {n: result["identified"][n] / truth[n] - 1 for n in space.names}
    write_text_atomic(out / "identified.json", json.dumps(result, indent=2) + "\n")
    write_text_atomic(out / "cost_history.json", json.dumps({k: r["history"] for k, r in runs.items()}) + "\n")
    batch.set_particles([space.full(x0)] + [space.full(best["x"])] * (worlds - 1))
    q, qd = batch.rollout(log)
    plot_fit(log, q[0], qd[0], q[1], qd[1], out / "fig2.png")
    return result


def plot_fit(log: JointLog, q_nom, qd_nom, q_id, qd_id, path: Path) -> None:
    """Fig. 2 style: recorded vs simulated joint position and velocity, before and after."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 6, figsize=(18, 5.5), constrained_layout=True, sharex=True)
    for j in range(6):
        for row, (rec, nom, ident, unit) in enumerate(((log.q, q_nom, q_id, "rad"), (log.qd, qd_nom, qd_id, "rad/s"))):
            ax = axes[row, j]
            ax.plot(log.time, rec[:, j], "k", lw=2, label="recorded")
            ax.plot(log.time, nom[:, j], "--", label="nominal")
            ax.plot(log.time, ident[:, j], ":", lw=2, label="identified")
            ax.set_title(f"joint {j + 1} {'position' if row == 0 else 'velocity'} [{unit}]", fontsize=9)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    plt.close(fig)


def run_cli(args) -> dict:
    groups = [g.strip() for g in args.params.split(",") if g.strip()]
    truth = None
    if args.synthetic:
        from warp_nutbolt.sysid.synthetic import synthetic_log

        cfg = SimConfig(device=args.device)  # the swarm's device: a GPU run then compiles one set of kernels, not two
        commanded = None
        if args.excitation is not None:
            from warp_nutbolt.sysid.excitation_file import excitation_log_targets

            commanded = excitation_log_targets(args.excitation, cfg.physics_dt)
        log, truth = synthetic_log(groups, seconds=args.seconds, cfg=cfg, seed=args.seed, commanded=commanded)
        write_log(Path(args.out) / "synthetic_log.npz", log)
    else:
        log = read_log(args.data)
    r = identify(log, groups, args.particles, args.iterations, args.out, device=args.device, seed=args.seed, truth=truth, method=args.method, lm_iterations=args.lm_iterations)
    return {k: r[k] for k in ("best_method", "nominal_cost", "identified")} | {"cost": r["runs"][r["best_method"]]["cost"], "relative_error": r.get("relative_error"), "out": str(args.out)}
