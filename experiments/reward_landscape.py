"""The reward landscape: what fixed scripted behaviours earn under each reward preset.

Each behaviour is played through the env's action interface from the paper's start state for one
700-step episode in a few seeded worlds; we report the undiscounted return and the discounted
return at t = 0 (at the trainer's gamma), per preset. A reward fit for training pays the expert,
which succeeds, well above every behaviour that makes no progress. The table in docs/reward.md
comes from this script:

    python experiments/reward_landscape.py --worlds 4 --out experiments/results/reward_landscape.json

`--set KEY=VALUE` sets an env field as `train --set` does (JSON value, dotted for a group): the
landscape of another scene, e.g. the `learnable-gpu` preset's physics.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from warp_nutbolt.cli.arguments import _put_setting, _setting
from warp_nutbolt.config.task import REWARD_PRESETS
from warp_nutbolt.experts.unscrew_expert import TURN, ExpertPlan, PushUnscrewExpert
from warp_nutbolt.kernels.observations import obs_columns
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.tasks.make_env import make_env


class HoldOpen:
    """Zero motion, gripper open: the start pose held."""

    def __init__(self, env):
        self.n = env.num_worlds

    def act(self, obs):
        a = torch.zeros(self.n, 7)
        a[:, 6] = 1.0
        return a


class ExpertVariant:
    """The expert with a changed plan, and optionally its wrist action replaced while it turns."""

    def __init__(self, env, plan: ExpertPlan, turn_override=None):
        self.expert = PushUnscrewExpert(env, plan)
        self.expert.reset()
        self.turn_override, self.t = turn_override, 0

    def act(self, obs):
        a = self.expert.act(obs).clone()
        if self.turn_override is not None:
            turning = self.expert.phase == TURN
            a[turning, 5] = self.turn_override(self.t)
        self.t += 1
        return a


class IdealMotionInAir:
    """r_IM's ideal motion 60 mm above the nut (the start height), never touching it: turn the
    wrist the way J_TH says, close while turning off, open while winding back. (Beside the nut,
    at 45 or 80 mm, the arm still nudged it.)"""

    def __init__(self, env):
        self.col = obs_columns(env.task_cfg.time_input)
        self.scale = env.task_cfg.controller.position_scale

    def act(self, obs):
        c = self.col
        nut = obs[:, slice(*c["nut_position"])]
        tcp = obs[:, slice(*c["tcp_position"])]
        j_th = -obs[:, c["wrist_direction"][0]]  # eq. (10): J_TH = 1 while JT = -1
        a = torch.zeros(obs.shape[0], 7)
        goal = nut + torch.tensor([0.0, 0.0, 0.06])
        a[:, :3] = (0.7 * (goal - tcp) / self.scale).clamp(-1, 1)
        a[:, 5] = j_th
        a[:, 6] = -j_th
        return a


BEHAVIOURS = {
    "hold open": lambda env: HoldOpen(env),
    "grip and hold": lambda env: ExpertVariant(env, ExpertPlan(grasp_turns_left=1e3, turn_rate=0.0)),
    "oscillate while gripping": lambda env: ExpertVariant(
        env, ExpertPlan(grasp_turns_left=1e3, turn_rate=0.0), turn_override=lambda t: 1.0 if (t // 10) % 2 else -1.0
    ),
    "ideal motion in the air": lambda env: IdealMotionInAir(env),
    "grasp and turn to the wrist limit": lambda env: ExpertVariant(env, ExpertPlan(grasp_turns_left=1e3)),
    "push only (no final grasp)": lambda env: ExpertVariant(env, ExpertPlan(grasp_turns_left=-1e3)),
    "expert": lambda env: ExpertVariant(env, ExpertPlan()),
}
PROGRESS_FREE = ("hold open", "grip and hold", "oscillate while gripping", "ideal motion in the air")
"""Behaviours that leave the nut where it started (the test's comparison set)."""


def play(name: str, preset: str, worlds: int, seed: int, gamma: float, variant: str = "rt-ir", steps: int = 700, settings: dict | None = None) -> dict:
    """Returns of one behaviour, mean over worlds: undiscounted, discounted at t = 0, successes."""
    env = make_env(device="cpu", worlds=worlds, variant=variant, seed=seed, auto_reset=False, episode_length=steps, reward={"preset": preset}, **(settings or {}))
    behaviour = BEHAVIOURS[name](env)
    obs = env.reset()
    ret = torch.zeros(worlds, dtype=torch.float64)
    disc = torch.zeros(worlds, dtype=torch.float64)
    success = torch.zeros(worlds, dtype=torch.bool)
    running = torch.ones(worlds, dtype=torch.bool)
    """Worlds whose episode has not ended: the env is not reset here, so what a world would earn
    after a terminal step (`terminate_on_success`) belongs to no episode."""
    turns_to_go_start = None
    for t in range(steps):
        obs, reward, terminated, truncated, extras = env.step(behaviour.act(obs))
        r = torch.where(running, reward.to(torch.float64), 0.0)
        ret += r
        disc += (gamma**t) * r
        success |= running & (extras.metrics["success"] > 0)
        running &= ~(terminated | truncated).cpu()
        if turns_to_go_start is None:
            turns_to_go_start = extras.metrics["turns_to_go"].clone()
    turns = turns_to_go_start - extras.metrics["turns_to_go"]
    return {
        "return": float(ret.mean()),
        "discounted_return": float(disc.mean()),
        "success_rate": float(success.double().mean()),
        "nut_turns_up": float(turns.mean()),
    }


def landscape(worlds: int = 4, seed: int = 0, gamma: float | None = None, names=None, presets=None, settings: dict | None = None) -> dict:
    gamma = PPOConfig().gamma if gamma is None else gamma
    out = {"gamma": gamma, "worlds": worlds, "seed": seed, "steps": 700, "settings": settings or {}, "behaviours": {}}
    for name in names or BEHAVIOURS:
        out["behaviours"][name] = {p: play(name, p, worlds, seed, gamma, settings=settings) for p in presets or REWARD_PRESETS}
    return out


def markdown(result: dict) -> str:
    presets = list(next(iter(result["behaviours"].values())))
    head = "| behaviour | success | nut turns up | " + " | ".join(f"{p}: return | {p}: discounted (gamma {result['gamma']})" for p in presets) + " |"
    lines = [head, "|---|---:|---:|" + "---:|---:|" * len(presets)]
    for name, per in result["behaviours"].items():
        first = per[presets[0]]
        cells = [f"{per[p]['return']:,.0f} | {per[p]['discounted_return']:,.1f}" for p in presets]
        lines.append(f"| {name} | {first['success_rate']:.0%} | {first['nut_turns_up']:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma", type=float, default=None, help="discount (default: the trainer's)")
    ap.add_argument("--set", dest="settings", action="append", type=_setting, default=[], metavar="KEY=VALUE",
                    help="set an env field, nested with dots, VALUE in JSON (e.g. gripper.stiction=true); repeatable")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("experiments/results/reward_landscape.json"))
    args = ap.parse_args()
    from warp_nutbolt.io.atomic_write import write_json_atomic

    settings: dict = {}
    for path, value in args.settings:
        _put_setting(settings, path, value)
    result = landscape(args.worlds, args.seed, args.gamma, settings=settings)
    write_json_atomic(args.out, result)
    print(markdown(result))
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
