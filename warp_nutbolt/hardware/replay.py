"""Drive the simulated UR5e open-loop with an exported trajectory, as the paper's hardware run did.

The arm starts at the trajectory's first point and the nut where the source episode's nut
started, in the simulation the episode ran in (its physics step, substeps and scene, from the
sidecar); at every physics step the PD targets are the trajectory sampled (linearly) at that time.
We report joint tracking error against the trajectory and what the nut did, judged by the
episode's own target C.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from warp_nutbolt.config.sim import ConfigError
from warp_nutbolt.hardware.play_ur import load_checked
from warp_nutbolt.hardware.sidecar import episode_sim_config, sidecar_path


def replay_trajectory(path: Path, device: str = "cpu", thread: str = "helix") -> dict:
    """One file's open-loop replay (`replay_trajectories` with one world)."""
    return replay_trajectories([path], device, thread)[0]


def replay_trajectories(paths: list[Path], device: str = "cpu", thread: str = "helix") -> list[dict]:
    """Replay several files at once, one world each, in the one simulation their episodes ran in
    (the sidecars must agree on it). A file shorter than the longest holds its last sample; each
    report covers its own file's duration."""
    import newton
    import warp as wp

    from warp_nutbolt.config.task import RewardParams, target_point
    from warp_nutbolt.evaluation.turn_counter import TurnCounter
    from warp_nutbolt.sim.simulator import Simulator

    if not paths:
        raise ConfigError("replay needs at least one trajectory file")
    # The same check a real arm's run gets: a file with NaN or a jump is refused before it runs.
    files = [load_checked(p)[0] for p in paths]
    metas = [json.loads(sidecar_path(p).read_text()) if sidecar_path(p).exists() else {} for p in paths]
    cfg = episode_sim_config(metas[0], device, thread)
    for p, meta in zip(paths[1:], metas[1:]):
        if episode_sim_config(meta, device, thread) != cfg:
            raise ConfigError(f"{p} was recorded in another simulation than {paths[0]} (physics step, robot or scene); replay them separately")
    worlds = len(paths)
    sim = Simulator(dataclasses.replace(cfg, worlds=worlds))
    arm, fingers = sim.arm_coords(), sim.finger_coords()
    nut_coords = sim.indices.nut_coord.numpy()
    q = sim.state_0.joint_q.numpy().copy()
    angle = np.zeros(worlds, dtype=np.float32)
    for w, (data, meta) in enumerate(zip(files, metas)):
        # place_nut puts every world's nut at one angle: take world w's from its own placement.
        if meta.get("start_nut_turns"):  # the nut where the episode's nut started: thread angle, height and yaw
            sim.thread.place_nut(meta["start_nut_turns"])
            pose = slice(nut_coords[w], nut_coords[w] + 7)  # the nut's free joint: position, xyzw
            q[pose] = sim.state_0.joint_q.numpy()[pose]
            angle[w] = sim.thread.thread_angle.numpy()[w]
        q[arm[w]] = data[0, 1:7]
        q[fingers[w]] = 0.5 * data[0, 7]
    sim.state_0.joint_q.assign(q)
    sim.thread.thread_angle.assign(angle)
    newton.eval_fk(sim.model, sim.state_0.joint_q, sim.state_0.joint_qd, sim.state_0)
    targets = sim.control.joint_target_q.numpy().copy()
    targets[arm], targets[fingers] = q[arm], q[fingers]
    sim.control.joint_target_q.assign(targets)

    dt = sim.cfg.physics_dt
    own_steps = np.array([int(math.floor(data[-1, 0] / dt)) for data in files])
    steps = int(own_steps.max())
    times = (np.arange(steps) + 1) * dt
    want = np.stack([np.stack([np.interp(times, data[:, 0], data[:, 1 + j]) for j in range(7)], axis=1) for data in files])  # [W, S, 7]
    start = sim.nut_pose()
    counter = TurnCounter(start)
    errors = np.zeros((worlds, steps, 6))
    end, separated, turns = start.copy(), np.zeros(worlds, dtype=bool), np.zeros(worlds)
    for k in range(steps):
        targets[arm] = want[:, k, :6]
        targets[fingers] = 0.5 * want[:, k, 6:7]
        sim.control.joint_target_q.assign(targets)
        sim.physics_step()
        errors[:, k] = sim.state_0.joint_q.numpy()[arm] - want[:, k, :6]
        if k % sim.cfg.substeps == 0 or k + 1 in own_steps:
            pose = sim.nut_pose()
            counter.update(pose)
            ending = own_steps == k + 1  # a file's report is taken at its own end
            end[ending] = pose[ending]
            separated[ending] = sim.thread.engaged.numpy()[ending] == 0
            turns[ending] = counter.turns[ending]
    wp.synchronize_device(sim.device)
    sim.check_capacity()
    reports = []
    for w, (path, meta) in enumerate(zip(paths, metas)):
        n = own_steps[w]
        # The episode's own target and band where the file names them (files before 2026-12-17 do not).
        band = meta.get("separation_band") or RewardParams().separation_band
        target_z = meta["target"][2] if meta.get("target") else target_point(sim.cfg, RewardParams())[2]
        reports.append({
            "trajectory": str(path),
            "physics_steps": int(n),
            "duration_s": float(n * dt),
            "tracking_error_max_rad": np.abs(errors[w, :n]).max(axis=0).tolist(),
            "tracking_error_rms_rad": np.sqrt((errors[w, :n] ** 2).mean(axis=0)).tolist(),
            "nut_turns": float(turns[w]),
            "nut_rise_mm": float(1000 * (end[w, 2] - start[w, 2])),
            "episode_nut_turns": meta.get("episode_nut_turns"),
            "nut_separated": bool(separated[w]),
            "physics_dt_s": dt,
            "nut_within_target_band": bool(abs(target_z - end[w, 2]) < band),
        })  # fmt: skip
    return reports
