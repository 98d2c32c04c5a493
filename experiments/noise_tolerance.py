"""Does a controller still unscrew the nut when its actions carry exploration noise?

Plays the scripted expert (`--expert`, with `--smooth` for `ExpertPlan.smooth_alignment`) or a
checkpoint's mean action (`--checkpoint`) from the paper's start, one 700-step episode in each of
`--trials` worlds (trial i seeded `--seed + i`, as `eval` seeds them), adding Gaussian noise of
standard deviation SIGMA to each of the 7 action components before the action box's clip, as PPO's
sampling does. Reports, per SIGMA, the episodes that reached C and those that took the nut off the
thread. PPO learns from what its noisy episodes reach: a controller that loses every success
under its sampling noise gives it nothing to reinforce.

    python experiments/noise_tolerance.py --checkpoint CKPT --sigma 0.01 0.05 --seed 600000 --trials 16 --out DIR/noise.json
    python experiments/noise_tolerance.py --expert --smooth --sigma 0 --seed 400000 --trials 16 --out DIR/expert.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from warp_nutbolt.evaluation.recorder import policy_env
from warp_nutbolt.experts.unscrew_expert import ExpertPlan, PushUnscrewExpert
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.checkpoint import load_checkpoint
from warp_nutbolt.tasks.make_env import make_env

POLICY_STEPS = 700
EXPERT_PHYSICS = {"physics_dt": 1.0 / 480.0, "substeps": 24}
"""The expert plays at the step the DAgger policies train at."""


def controller(args, state: dict | None):
    """A fresh env of `--trials` worlds from the paper's start, and the controller's action there."""
    if args.expert:
        env = make_env(device="cpu", worlds=args.trials, variant="rt-ir", seed=args.seed, auto_reset=False, episode_length=POLICY_STEPS, **EXPERT_PHYSICS)
        expert = PushUnscrewExpert(env, ExpertPlan(orbit_from_tool=True, smooth_alignment=args.smooth))
        with torch.inference_mode():
            expert.reset()
        return env, expert.act
    env, act, _ = policy_env(args.checkpoint, state, args.trials, args.seed, episode_length=POLICY_STEPS)
    return env, act


def play(args, state: dict | None, sigma: float) -> dict:
    env, act = controller(args, state)
    noise = torch.Generator().manual_seed(args.seed)
    obs = env.reset()
    success = torch.zeros(args.trials, dtype=torch.bool)
    separated = torch.zeros(args.trials, dtype=torch.bool)
    for _ in range(POLICY_STEPS):
        action = act(obs)
        if sigma:
            action = action + sigma * torch.randn(action.shape, generator=noise)
        obs, _, _, _, extras = env.step(action.clamp(-1.0, 1.0))
        success |= extras.metrics["success"] > 0
        separated |= extras.metrics["separated"] > 0
    return {"sigma": sigma, "trials": args.trials, "successes": int(success.sum()), "separated": int(separated.sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    who = ap.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", type=Path)
    who.add_argument("--expert", action="store_true")
    ap.add_argument("--smooth", action="store_true", help="with --expert: ExpertPlan.smooth_alignment")
    ap.add_argument("--sigma", type=float, nargs="+", required=True)
    ap.add_argument("--seed", type=int, required=True, help="trial i is seeded SEED + i; keep clear of evaluation seeds")
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    if args.smooth and not args.expert:
        ap.error("--smooth shapes the expert; give --expert")
    if args.checkpoint is not None and not args.checkpoint.is_file():
        ap.error(f"--checkpoint {args.checkpoint}: no such file")
    if args.trials < 1 or any(not s >= 0.0 for s in args.sigma):
        ap.error("--trials must be >= 1 and every --sigma >= 0")
    state = None if args.expert else load_checkpoint(args.checkpoint)
    rows = []
    for sigma in args.sigma:
        rows.append(play(args, state, sigma))
        print(json.dumps(rows[-1]), flush=True)
    who = {"expert": {"smooth_alignment": args.smooth, "orbit_from_tool": True}} if args.expert else {"checkpoint": str(args.checkpoint)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out, json.dumps({**who, "seed": args.seed, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
