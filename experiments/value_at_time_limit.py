"""How far each policy's critic is from the returns it predicts, near the time limit.

The paper leaves open why partial-episode bootstrapping (PEB) did worse than plain PPO: at a
time-limit state PEB's value target is its own bootstrap, not any observed reward, and the
value of such a state depends on whether the nut is by then unscrewed, dropped or lifted. This
plays a checkpoint's policy (its mean action) from the paper's start in seeded worlds, past the
time limit, and compares its critic's V(s_t) over the last steps before the limit with two
returns at its gamma:

- `truncated`: the rewards up to the limit only, the limit a terminal state (what plain PPO's
  critic is trained towards);
- `continued`: the rewards the same policy goes on to earn after the limit (what PEB's bootstrap
  stands for), over `--beyond` more steps.

The error at the limit itself, V(s_T) against the continued return from s_T, is the error of
PEB's bootstrap. Worlds are grouped by where they stand at the limit: the nut carried to C
(success), off the thread but not at C, or still on the thread.

Only for variants that do not observe the remaining time: past the limit that observation would
no longer be the one the policy trained with.

    python experiments/value_at_time_limit.py docs/results/policies/table1-gpu-ppo.pt docs/results/policies/table1-gpu-peb.pt \
        --worlds 32 --seed 6100000 --out experiments/results/value_at_time_limit.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

OUTCOMES = ("success", "separated, not at C", "on the thread")
"""Where a world stands at the time limit."""


def discounted_from(rewards: np.ndarray, gamma: float, start: int, end: int) -> np.ndarray:
    """sum_{k=start}^{end-1} gamma^(k-start) r_k per world; `rewards` is [steps, worlds]."""
    weights = gamma ** np.arange(end - start, dtype=np.float64)
    return (weights[:, None] * rewards[start:end]).sum(axis=0)


def play(checkpoint: Path, worlds: int, seed: int, beyond: int, device: str = "cpu") -> dict:
    """Values, rewards and outcomes of one policy over its time limit and `beyond` steps more."""
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.evaluation.recorder import evaluation_overrides, load_policy_agent
    from warp_nutbolt.io.checkpoint import load_checkpoint
    from warp_nutbolt.tasks.make_env import env_configs, make_env

    state = load_checkpoint(checkpoint)
    cfg = TrainConfig.from_dict(state["config"])
    _, task_cfg = env_configs(variant=cfg.variant, **cfg.env_overrides)
    if task_cfg.time_input:
        raise SystemExit(f"{checkpoint}: variant {cfg.variant} observes the remaining time; past the limit it would see another time")
    limit = task_cfg.episode_length
    overrides = evaluation_overrides(cfg.env_overrides, limit + beyond)
    env = make_env(device=device, worlds=worlds, variant=cfg.variant, thread=cfg.thread, seed=seed, **overrides)
    agent = load_policy_agent(checkpoint, state, cfg, env)
    obs = env.reset()
    values, rewards = [], []
    outcome = None
    ever_success = torch.zeros(worlds, dtype=torch.bool)
    with torch.inference_mode():
        for t in range(limit + beyond):
            values.append(agent.value(obs).reshape(-1).double().cpu().numpy())
            obs, reward, _, _, extras = env.step(agent.act_deterministic(obs, batch_invariant=True))
            rewards.append(reward.double().cpu().numpy())
            ever_success |= (extras.metrics["success"] > 0).cpu()
            if t == limit - 1:
                separated = (extras.metrics["separated"] > 0).cpu().numpy()
                outcome = np.where(ever_success.numpy(), 0, np.where(separated, 1, 2))
        values.append(agent.value(obs).reshape(-1).double().cpu().numpy())
    return {"variant": cfg.variant, "gamma": cfg.ppo.gamma, "limit": limit, "values": np.stack(values), "rewards": np.stack(rewards),
            "outcome": outcome, "lineage": state.get("lineage")}  # fmt: skip


def traces(run: dict, window: int) -> dict:
    """Per outcome: the critic's error against each return, mean over its worlds, at each of the
    last `window` steps before the limit and at the limit."""
    gamma, limit, v, r = run["gamma"], run["limit"], run["values"], run["rewards"]
    steps = list(range(limit - window, limit + 1))
    truncated = np.stack([discounted_from(r, gamma, t, limit) for t in steps])
    continued = np.stack([discounted_from(r, gamma, t, len(r)) for t in steps])
    out = {}
    for k, name in enumerate(OUTCOMES):
        worlds = run["outcome"] == k
        if not worlds.any():
            continue
        vt = v[steps][:, worlds]
        out[name] = {
            "worlds": int(worlds.sum()),
            "value": vt.mean(axis=1).tolist(),
            "error_vs_truncated": (vt - truncated[:, worlds]).mean(axis=1).tolist(),
            "error_vs_continued": (vt - continued[:, worlds]).mean(axis=1).tolist(),
            "at_limit": {
                "value": float(vt[-1].mean()),
                "continued_return": float(continued[-1, worlds].mean()),
                "bootstrap_error_rms": float(np.sqrt(((vt[-1] - continued[-1, worlds]) ** 2).mean())),
            },
        }
    return out


def plot(results: dict, window: int, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warp_nutbolt.io.atomic_write import atomic_file

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    x = np.arange(-window, 1)
    for name, res in results["policies"].items():
        for outcome, tr in res["traces"].items():
            for ax, key in zip(axes, ("error_vs_truncated", "error_vs_continued")):
                ax.plot(x, tr[key], label=f"{name}: {outcome} ({tr['worlds']})")
    for ax, title in zip(axes, ("V(s) - return to the limit", "V(s) - return continued past it")):
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(title)
        ax.set_xlabel("policy steps to the time limit")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    with atomic_file(out, "wb") as f:
        fig.savefig(f, dpi=120, format="png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", type=Path, nargs="+")
    ap.add_argument("--worlds", type=int, default=32)
    ap.add_argument("--seed", type=int, default=6100000, help="world i is seeded seed + i (choose seeds no training used)")
    ap.add_argument("--beyond", type=int, default=460, help="steps played past the limit (gamma 0.99: 460 leave 1%% of the tail)")
    ap.add_argument("--window", type=int, default=100, help="steps before the limit to trace")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=Path, default=Path("experiments/results/value_at_time_limit.json"))
    args = ap.parse_args()
    from warp_nutbolt.io.atomic_write import write_json_atomic

    results = {"worlds": args.worlds, "seed": args.seed, "beyond": args.beyond, "window": args.window, "policies": {}}
    for path in args.checkpoints:
        run = play(path, args.worlds, args.seed, args.beyond, args.device)
        results["policies"][path.stem] = {"checkpoint": str(path), "variant": run["variant"], "gamma": run["gamma"],
                                          "lineage": run["lineage"], "traces": traces(run, args.window)}  # fmt: skip
    write_json_atomic(args.out, results)
    plot(results, args.window, args.out.with_suffix(".png"))
    for name, res in results["policies"].items():
        for outcome, tr in res["traces"].items():
            a = tr["at_limit"]
            print(f"{name} ({res['variant']}), {outcome}, {tr['worlds']} worlds: V(s_T) {a['value']:.1f}, continued return "
                  f"{a['continued_return']:.1f}, bootstrap rms error {a['bootstrap_error_rms']:.1f}")
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
