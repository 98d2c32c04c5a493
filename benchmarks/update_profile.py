"""What bounds the PPO update on a GPU: its wall time against the GPU's busy time.

Trains `rt-ir` for a few iterations at `--worlds`, then profiles one more update with
torch.profiler. If the kernels' summed device time is far below the update's wall time, the
update is launch-bound (Python and kernel-launch overhead), not compute-bound.

With `--synthetic` there is no env (nothing for Warp to compile): the learner updates from random
rollouts of the nut task's shapes, eagerly and as a graph in one process, and the update's wall
time is compared between the two.

Usage: python benchmarks/update_profile.py --out DIR [--worlds 4096] [--warm-iterations 3] [--cuda-graph on|off]
       python benchmarks/update_profile.py --out DIR --synthetic [--worlds 4096] [--repeats 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.io.atomic_write import write_json_atomic
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.training import make_trainer


def synthetic_updates(worlds: int, device: str, repeats: int, obs_dim: int, action_dim: int) -> dict:
    """Update wall time per mode on random rollouts of the nut task's shapes. Torch only: it
    runs where Warp is not installed."""
    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.learners.ppo.storage import RolloutStorage

    dev = torch.device(device)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    out = {}
    for graph in (False, True):
        torch.manual_seed(0)
        cfg = PPOConfig(cuda_graph=graph)
        agent = PPOAgent(cfg, obs_dim, action_dim, dev)
        st = RolloutStorage(cfg.rollout_steps, worlds, obs_dim, action_dim, dev)
        for t in range(cfg.rollout_steps):
            obs = torch.randn(worlds, obs_dim, device=dev)
            st.obs[t], (st.actions[t], st.log_probs[t], st.values[t]) = obs, agent.act(obs)
            st.rewards[t] = torch.randn(worlds, device=dev)
        times = []
        for k in range(repeats + 1):  # the first update also warms up and captures
            sync()
            start = time.perf_counter()
            agent.update(st, torch.zeros(worlds, device=dev), False, torch.Generator().manual_seed(k))
            sync()
            times.append(time.perf_counter() - start)
        out["graph" if graph else "eager"] = {
            "first_s": times[0],
            "update_s": times[1:],
            "mean_s": sum(times[1:]) / repeats,
            "graphed": agent.graphed,
        }
    out["speedup"] = out["eager"]["mean_s"] / out["graph"]["mean_s"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--worlds", type=int, default=4096)
    ap.add_argument("--warm-iterations", type=int, default=3)
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--cuda-graph", choices=("on", "off"), default="on", help="replay the minibatch step as a CUDA graph")
    ap.add_argument("--synthetic", action="store_true", help="no env: time updates on random rollouts, both modes")
    ap.add_argument("--repeats", type=int, default=6)
    # rt-ir's env.obs_dim and env.action_dim (tests/test_env.py checks them)
    ap.add_argument("--obs-dim", type=int, default=42)
    ap.add_argument("--action-dim", type=int, default=7)
    args = ap.parse_args()
    if args.synthetic:
        name = torch.cuda.get_device_name() if args.device.startswith("cuda") else "cpu"
        result = {
            "device_name": name,
            "date": time.strftime("%Y-%m-%d"),
            "worlds": args.worlds,
            "obs_dim": args.obs_dim,
            "action_dim": args.action_dim,
            **synthetic_updates(args.worlds, args.device, args.repeats, args.obs_dim, args.action_dim),
        }
        write_json_atomic(args.out / "update_synthetic.json", result)
        for mode in ("eager", "graph"):
            r = result[mode]
            print(
                f"{mode:5s}: update {r['mean_s'] * 1e3:.1f} ms (mean of {args.repeats}; first {r['first_s'] * 1e3:.0f} ms), graphed={r['graphed']}"
            )
        print(f"graph speed-up {result['speedup']:.2f}x on {name}")
        return
    ppo = PPOConfig(cuda_graph=args.cuda_graph == "on")
    cfg = TrainConfig(
        variant="rt-ir",
        device=args.device,
        worlds=args.worlds,
        iterations=args.warm_iterations + 1,
        env_overrides={"episode_length": 700},
        ppo=ppo,
    )
    trainer = make_trainer(cfg, Path(tempfile.mkdtemp()))
    records = [trainer.iterate() for _ in range(args.warm_iterations)]
    trainer._rollout()
    last_values = trainer.agent.value(trainer.obs)
    sync = torch.cuda.synchronize if trainer.device.type == "cuda" else (lambda: None)
    sync()
    activities = [torch.profiler.ProfilerActivity.CPU] + (
        [torch.profiler.ProfilerActivity.CUDA] if trainer.device.type == "cuda" else []
    )
    with torch.profiler.profile(activities=activities) as prof:
        start = time.perf_counter()
        trainer.agent.update(trainer.storage, last_values, cfg.bootstrap_truncation, trainer.generator)
        sync()
        wall = time.perf_counter() - start
    events = prof.key_averages()
    device_us = sum(e.self_device_time_total for e in events)
    launches = sum(e.count for e in events if e.key.startswith(("cudaLaunchKernel", "cuLaunchKernel", "cudaLaunchKernelExC")))
    top = sorted(events, key=lambda e: e.self_device_time_total, reverse=True)[:12]
    result = {
        "device_name": torch.cuda.get_device_name(trainer.device) if trainer.device.type == "cuda" else "cpu",
        "date": time.strftime("%Y-%m-%d"),
        "worlds": args.worlds,
        "cuda_graph": trainer.agent.graphed,
        "minibatch_steps": cfg.ppo.epochs * cfg.ppo.minibatches,
        "update_wall_s_profiled": wall,
        "gpu_busy_s": device_us / 1e6,
        "kernel_launches": launches,
        "warm_iterations": [
            {k: r[k] for k in ("transitions_per_s", "rollout_s", "update_s", "update_fraction")} for r in records
        ],
        "top_device_ops": [{"name": e.key, "count": e.count, "device_ms": e.self_device_time_total / 1e3} for e in top],
    }
    write_json_atomic(args.out / f"update_profile_graph_{args.cuda_graph}.json", result)
    for r in result["warm_iterations"]:
        print(f"iteration: rollout {r['rollout_s']:.3f} s, update {r['update_s']:.3f} s, share {100 * r['update_fraction']:.1f}%")
    print(f"profiled update: wall {wall:.3f} s, GPU busy {device_us / 1e6:.3f} s, {launches} kernel launches")
    for e in result["top_device_ops"]:
        print(f"  {e['device_ms']:8.2f} ms  x{e['count']:5d}  {e['name'][:90]}")


if __name__ == "__main__":
    main()
