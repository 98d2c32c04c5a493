"""Where does an imitated policy part from the expert it imitated? Per expert phase.

Plays a checkpoint's mean action from the paper's start (one 700-step episode in each of
`--trials` worlds, trial i seeded `--seed + i` as `eval` seeds them) while the scripted expert DAgger
used (`--smooth` for its smooth alignment) watches the same observations: each step is counted in the
expert's phase, and the squared difference between the policy's and the expert's action (both in
the action box) is summed per phase and action component. A phase where the policy spends far
longer than the expert's own episodes do (their phase steps: `--expert-too`), with a large error in
one component, is where imitation failed.

    python experiments/dagger_phase_errors.py --checkpoint CKPT --seed 600000 --trials 16 --out DIR/phases.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from warp_nutbolt.evaluation.recorder import policy_env
from warp_nutbolt.experts.unscrew_expert import PHASE_NAMES, ExpertPlan, PushUnscrewExpert
from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.checkpoint import load_checkpoint

POLICY_STEPS = 700


def play(checkpoint: Path, state: dict, seed: int, trials: int, smooth: bool, policy_acts: bool = True) -> dict:
    """The checkpoint's mean action (or, with `policy_acts` off, the expert itself) from the
    paper's start in the checkpoint's evaluation env."""
    env, policy, _ = policy_env(checkpoint, state, trials, seed, episode_length=POLICY_STEPS)
    expert = PushUnscrewExpert(env, ExpertPlan(orbit_from_tool=True, smooth_alignment=smooth))
    obs = env.reset()
    with torch.inference_mode():
        expert.reset()
    phases = len(PHASE_NAMES)
    steps = torch.zeros(trials, phases, dtype=torch.long)
    squared = torch.zeros(phases, env.action_dim, dtype=torch.float64)
    success = torch.zeros(trials, dtype=torch.bool)
    for _ in range(POLICY_STEPS):
        label = expert.act(obs).clamp(-1.0, 1.0)
        phase = expert.phase.clone()
        action = policy(obs).clamp(-1.0, 1.0) if policy_acts else label
        steps[torch.arange(trials), phase] += 1
        squared.index_add_(0, phase, ((action - label) ** 2).double())
        obs, _, _, _, extras = env.step(action)
        success |= extras.metrics["success"] > 0
    total = steps.sum(0)
    return {
        "successes": int(success.sum()),
        "trials": trials,
        "mean_steps_per_phase": {PHASE_NAMES[p]: float(total[p]) / trials for p in range(phases)},
        "mean_squared_error_per_phase": {PHASE_NAMES[p]: (squared[p] / int(total[p])).tolist() for p in range(phases) if total[p]},
        "per_trial": [{"success": bool(success[w]), "steps": {PHASE_NAMES[p]: int(steps[w, p]) for p in range(phases) if steps[w, p]}} for w in range(trials)],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--smooth", action="store_true", help="the expert with ExpertPlan.smooth_alignment")
    ap.add_argument("--expert-too", action="store_true", help="also the expert's own episodes from the same seeds")
    ap.add_argument("--seed", type=int, required=True, help="trial i is seeded SEED + i; keep clear of evaluation seeds")
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    if not args.checkpoint.is_file():
        ap.error(f"--checkpoint {args.checkpoint}: no such file")
    if args.trials < 1:
        ap.error("--trials must be >= 1")
    state = load_checkpoint(args.checkpoint)
    out = {"checkpoint": str(args.checkpoint), "seed": args.seed, "smooth_expert": args.smooth}
    out["policy"] = play(args.checkpoint, state, args.seed, args.trials, args.smooth)
    if args.expert_too:
        out["expert"] = play(args.checkpoint, state, args.seed, args.trials, args.smooth, policy_acts=False)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out, json.dumps(out, indent=2) + "\n")
    print(json.dumps({k: {"successes": v["successes"], "steps": v["mean_steps_per_phase"]} for k, v in out.items() if isinstance(v, dict)}))


if __name__ == "__main__":
    main()
