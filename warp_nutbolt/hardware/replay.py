"""Drive the simulated UR5e open-loop with an exported trajectory, as the paper's hardware run did.

The arm starts at the trajectory's first point and the nut where the source episode's nut
started, in the simulation the episode ran in (its physics step, substeps and scene, from the
sidecar); at every physics step the PD targets are the trajectory sampled (linearly) at that time.
We report joint tracking error against the trajectory and what the nut did, judged by the
episode's own target C.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from warp_nutbolt.hardware.export import sidecar_path
from warp_nutbolt.hardware.play_ur import load_checked


def episode_sim_config(meta: dict, device: str, thread: str):
    """One world of the simulation the exported episode ran in (its physics step, substeps, robot
    and scene, from the sidecar's sim_config), on `device` with `thread`; the defaults for a file
    whose sidecar has none."""
    from warp_nutbolt.config import SimConfig, config_from_dict

    recorded = meta.get("sim_config")
    if not recorded:
        return SimConfig(worlds=1, device=device, thread=thread)
    return config_from_dict(SimConfig, {**recorded, "worlds": 1, "device": device, "thread": thread})


def replay_trajectory(path: Path, device: str = "cpu", thread: str = "helix") -> dict:
    import newton
    import warp as wp

    from warp_nutbolt.simulator import Simulator
    from warp_nutbolt.task_config import RewardParams, target_point
    from warp_nutbolt.turn_counter import TurnCounter

    # The same check a real arm's run gets: a file with NaN or a jump is refused before it runs.
    data, _, _ = load_checked(path)
    meta_path = sidecar_path(path)
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    sim = Simulator(episode_sim_config(meta, device, thread))
    arm, fingers = sim.arm_coords()[0], sim.finger_coords()[0]
    q = sim.state_0.joint_q.numpy()
    q[arm] = data[0, 1:7]
    q[fingers] = 0.5 * data[0, 7]
    start_turns = meta.get("start_nut_turns", 0.0)
    sim.state_0.joint_q.assign(q)
    if start_turns:  # the nut where the episode's nut started: same thread angle, height and yaw
        sim.thread.place_nut(start_turns)
    newton.eval_fk(sim.model, sim.state_0.joint_q, sim.state_0.joint_qd, sim.state_0)
    targets = sim.control.joint_target_q.numpy()
    targets[arm], targets[fingers] = q[arm], q[fingers]
    sim.control.joint_target_q.assign(targets)

    dt = sim.cfg.physics_dt
    steps = int(math.floor(data[-1, 0] / dt))
    times = (np.arange(steps) + 1) * dt
    want = np.stack([np.interp(times, data[:, 0], data[:, 1 + j]) for j in range(7)], axis=1)
    start = sim.nut_pose()
    counter = TurnCounter(start)
    errors = np.zeros((steps, 6))
    for k in range(steps):
        targets[arm] = want[k, :6]
        targets[fingers] = 0.5 * want[k, 6]
        sim.control.joint_target_q.assign(targets)
        sim.physics_step()
        errors[k] = sim.state_0.joint_q.numpy()[arm] - want[k, :6]
        if k % sim.cfg.substeps == 0:
            counter.update(sim.nut_pose())
    wp.synchronize_device(sim.device)
    sim.check_capacity()
    end = sim.nut_pose()
    separated = bool(sim.thread.engaged.numpy()[0] == 0)
    # The episode's own target and band where the file names them (files before 2026-12-17 do not).
    band = meta.get("separation_band") or RewardParams().separation_band
    target_z = meta["target"][2] if meta.get("target") else target_point(sim.cfg, RewardParams())[2]
    return {
        "trajectory": str(path),
        "physics_steps": steps,
        "duration_s": steps * dt,
        "tracking_error_max_rad": np.abs(errors).max(axis=0).tolist(),
        "tracking_error_rms_rad": np.sqrt((errors**2).mean(axis=0)).tolist(),
        "nut_turns": float(counter.turns[0]),
        "nut_rise_mm": float(1000 * (end[0, 2] - start[0, 2])),
        "episode_nut_turns": meta.get("episode_nut_turns"),
        "nut_separated": separated,
        "physics_dt_s": dt,
        "nut_within_target_band": bool(abs(target_z - end[0, 2]) < band),
    }
