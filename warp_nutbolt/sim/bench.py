"""Throughput of the full scene: policy steps (6 physics steps each) per second, batched.

Every nut is driven by a torque above the thread friction, so the thread model does real work.
Two loops run on one scene: physics alone (`Simulator.step`, the arm holding its pose), then the
whole task step (`env.step`: controller, physics, contact sensor, observation, reward, episode
bookkeeping and masked resets) under fixed random actions. Warm-up steps (kernel compilation,
graph capture) are excluded; each timed loop has one host synchronisation, at its end. After
the physics loop the same loop runs as many steps again, untimed, reading the nuts' poses after
every step, and counts the worlds whose torque-driven nut passed through the thread while on it
(`pass_through_faults`, evaluation/pass_through.py), from the same start and with the torque cut
at one turn per second, so that the count can follow the nuts' turns.
"""

from __future__ import annotations

import datetime
import os
import platform
import time

import numpy as np
import warp as wp

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.evaluation.pass_through import helix_departure, pass_through_faults
from warp_nutbolt.evaluation.turn_counter import TurnCounter
from warp_nutbolt.io.checkpoint import assign_saved_arrays, saved_arrays
from warp_nutbolt.sim.simulator import Simulator


def device_name(device: str) -> str:
    d = wp.get_device(device)
    if d.is_cuda:
        return d.name
    return f"CPU ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)"


def _timed(step, device, steps: int, warmup: int) -> float:
    for _ in range(warmup):
        step()
    wp.synchronize_device(device)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    wp.synchronize_device(device)
    return time.perf_counter() - start


COUNT_SPIN_LIMIT = 2.0 * np.pi
"""Spin [rad/s] the torque may drive a nut to while faults are counted: one turn per second, the
pace of an unscrewing hand. Unlimited, 0.2 N m spins a free nut of a few grams to thousands of
rad/s within a step, and no nut on a thread meets that."""
MAX_TURNS_PER_SAMPLE = 0.5
"""The turn count reads the nut's yaw once per policy step, so it follows a nut turning less than
half a turn between two readings; a faster nut's turns alias and its departure means nothing."""


def count_pass_through(step, sim: Simulator, steps: int) -> tuple[int | None, float]:
    """Worlds whose nut left its thread's helix by a pitch or more while on the thread (below the
    separation height, and held by the thread model) over `steps` calls of `step`, untimed; and the
    fastest nut's turns per policy step. The count is None where a nut turned faster than
    MAX_TURNS_PER_SAMPLE between two readings: a torque on a free nut of a few grams spins it up to
    thousands of rad/s on a low-friction thread (docs/reproduction.md, "The sdf thread")."""
    nut_bolt = sim.cfg.nut_bolt
    spin_dofs = sim.indices.nut_dof.numpy()[:, None] + np.arange(3, 6)  # the free joint's angular velocity
    pose = sim.nut_pose()
    counter = TurnCounter(pose)
    heights, turns, engaged = [], [], []
    fastest = 0.0
    for k in range(steps + 1):
        if k:
            step()
            pose = sim.nut_pose()
            counter.update(pose)
        spin = np.linalg.norm(sim.state_0.joint_qd.numpy()[spin_dofs], axis=1)
        fastest = max(fastest, float(spin.max()) * sim.cfg.policy_dt / (2.0 * np.pi))
        heights.append(pose[:, 2])
        turns.append(counter.turns.copy())
        engaged.append((sim.thread.engaged.numpy() > 0) & (pose[:, 2] < nut_bolt.separation_height))
    if fastest > MAX_TURNS_PER_SAMPLE:
        return None, fastest
    departure = helix_departure(np.stack(heights, 1), np.stack(turns, 1), np.stack(engaged, 1), nut_bolt.pitch, nut_bolt.right_hand)
    return int(pass_through_faults(departure, nut_bolt.pitch).sum()), fastest


def run_bench(
    cfg: SimConfig, steps: int = 20, warmup: int = 2, nut_torque: float = 0.2, env: bool = True, variant: str = "rt-ir"
) -> dict:
    """Time `steps` policy steps after `warmup`, physics alone and (if `env`) the task step."""
    if env:
        import torch

        from warp_nutbolt.config.task import TaskConfig
        from warp_nutbolt.tasks.unscrew import UnscrewEnv

        task = UnscrewEnv(cfg, TaskConfig(variant=variant, episode_length=max(700, steps + warmup)))
        task.reset()
        sim = task.sim
    else:
        sim = Simulator(cfg)
    start = saved_arrays(sim.state_arrays())
    sim.set_nut_torque(nut_torque)
    elapsed = _timed(sim.step, sim.device, steps, warmup)
    # Faults are counted from the same start, the torque cut at a spin the turn count follows.
    assign_saved_arrays(sim.state_arrays(), start)
    sim.set_nut_torque(nut_torque, spin_limit=COUNT_SPIN_LIMIT)
    faults, fastest = count_pass_through(sim.step, sim, steps)
    sim.check_capacity()
    world_steps = steps * cfg.worlds
    record = {
        "device": cfg.device,
        "device_name": device_name(cfg.device),
        "worlds": cfg.worlds,
        "thread": cfg.thread,
        "substeps": cfg.substeps,
        "physics_dt": cfg.physics_dt,
        "graph_captured": sim.graph_captured,
        "policy_steps_timed": steps,
        "seconds": elapsed,
        "policy_steps_per_s": world_steps / elapsed,
        "physics_steps_per_s": world_steps * cfg.substeps / elapsed,
        "pass_through_faults": faults,
        "nut_peak_turns_per_policy_step": fastest,
    }
    if faults is None:
        record["pass_through_unmeasured"] = (
            f"the torque-driven nuts turned up to {fastest:.1f} turns per policy step, more than the turn count "
            f"follows ({MAX_TURNS_PER_SAMPLE}); count pass-through faults with eval"
        )
    if env:
        generator = torch.Generator().manual_seed(0)
        actions = (2 * torch.rand((cfg.worlds, task.action_dim), generator=generator) - 1).to(task.torch_device)
        env_elapsed = _timed(lambda: task.step(actions), sim.device, steps, warmup)
        sim.check_capacity()
        # Random actions move the arm, so physics costs more here than in the still-arm loop;
        # the task's own kernels are therefore also timed alone.
        kernels = task.time_task_kernels(steps)
        record.update(
            {
                "env_variant": variant,
                "env_graph_captured": task.graph_captured,
                "env_seconds": env_elapsed,
                "env_steps_per_s": world_steps / env_elapsed,
                "env_cost_over_physics": env_elapsed / elapsed - 1.0,
                "task_kernels_seconds": kernels,
                "task_kernels_fraction_of_env_step": kernels / env_elapsed,
            }
        )
    record["peak_device_memory_bytes"] = peak_memory(sim.device)
    record["date"] = datetime.date.today().isoformat()
    return record


def peak_memory(device) -> int | None:
    """Peak bytes allocated by Warp's memory pool on a CUDA device; None on the CPU."""
    if not device.is_cuda:
        return None
    return int(wp.get_mempool_used_mem_high(device))
