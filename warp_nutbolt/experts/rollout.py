"""The scripted expert's episodes as data: start states for the curriculum, and (observation,
action, return) samples for pretraining a policy by behaviour cloning.

The expert plays in a separate env of the same configuration (curriculum off, one world per
seeded episode, the paper's 700-step limit whatever the training episodes' length), so its
observations are laid out exactly as the policy's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from warp_nutbolt.kernels.observations import obs_columns
from warp_nutbolt.learners.imitation.dagger import discounted_returns


def paper_start_task(task_cfg, auto_reset: bool):
    """`task_cfg` with every episode from the paper's start (curriculum off) and the paper's
    700-step limit, whatever the training episodes' length: where the expert plays."""
    from warp_nutbolt.config.task import TaskConfig

    return dataclasses.replace(
        task_cfg, curriculum=dataclasses.replace(task_cfg.curriculum, stages=(), start_stage=0, final_replay_share=0.0, expert_time=False), auto_reset=auto_reset,
        episode_length=TaskConfig().episode_length, episode_length_range=None,
    )  # fmt: skip


def play_expert(sim_cfg, task_cfg, episodes: int, action_noise: float = 0.0, seed: int = 0) -> dict:
    """Per-step arrays [T, E, ...] of `episodes` expert episodes from the paper's start: the
    observation before each action, the expert's action, the reward, and after the step the
    nut's thread angle, success, the controller's joint command and each finger's opening. With `action_noise` the env executes the
    expert's action plus Gaussian noise of that standard deviation while the data keep the
    expert's own action (DART): the closed-loop expert's recoveries teach a cloned policy to
    come back from its own mistakes, which cloning clean episodes did not."""
    from warp_nutbolt.experts.unscrew_expert import PushUnscrewExpert
    from warp_nutbolt.tasks.unscrew import UnscrewEnv

    tc = paper_start_task(task_cfg, auto_reset=False)
    env = UnscrewEnv(dataclasses.replace(sim_cfg, worlds=episodes), tc)
    expert = PushUnscrewExpert(env)
    obs = env.reset()
    expert.reset()
    out = {k: [] for k in ("obs", "actions", "rewards", "next_obs", "theta", "nut_pose", "success", "command", "fingers")}
    finger_coords = env.index["finger_coords"]
    nut_body, bolt_base = env.sim.indices.nut_body.numpy(), env.sim.indices.bolt_position.numpy()
    g = torch.Generator(device=env.torch_device).manual_seed(seed)
    for _ in range(tc.episode_length):
        action = expert.act(obs)
        out["obs"].append(obs.detach().cpu().numpy().copy())
        out["actions"].append(action.detach().cpu().numpy().copy())
        if action_noise > 0:
            action = (action + action_noise * torch.randn(action.shape, generator=g, device=action.device)).clamp(-1.0, 1.0)
        obs, reward, _, _, extras = env.step(action)
        out["rewards"].append(reward.detach().cpu().numpy().copy())
        out["success"].append(extras.metrics["success"].detach().cpu().numpy() > 0)
        out["next_obs"].append(obs.detach().cpu().numpy().copy())
        out["theta"].append(env.sim.thread.thread_angle.numpy().copy())
        out["nut_pose"].append(nut_pose_from_bolt(env.sim.state_0.body_q.numpy()[nut_body], bolt_base))
        out["command"].append(env.command.numpy().copy())
        out["fingers"].append(env.sim.state_0.joint_q.numpy()[finger_coords])
    return {k: np.stack(v) for k, v in out.items()} | {"time_input": tc.time_input}


def nut_pose_from_bolt(nut_body_q: np.ndarray, bolt_base: np.ndarray) -> np.ndarray:
    """Each world's nut pose (position, xyzw quaternion) with its position taken from the bolt's
    base [m], shape (worlds, 7), float32: the same in every world's frame."""
    pose = nut_body_q.astype(np.float32).copy()
    pose[:, :3] -= bolt_base
    return pose


def curriculum_start_bank(sim_cfg, task_cfg) -> dict | None:
    """The start bank of an expert-state curriculum (`expert_start_bank` of the expert's
    `curriculum.expert_episodes` episodes in this scene); None for any other curriculum."""
    cu = task_cfg.curriculum
    if not cu.draws_expert_states:
        return None
    return expert_start_bank(play_expert(sim_cfg, task_cfg, cu.expert_episodes), sim_cfg.nut_bolt)


def expert_start_bank(rollout: dict, nut_bolt) -> dict:
    """Every state after an expert step before its first success, sorted by turns to separation
    (fewest first; negative once the nut is off the thread and on its way up to C): arm joints,
    each finger's opening, the controller's command (arm and fingers), the nut's thread angle (its yaw;
    it stops at release), height and pose from the bolt's base (where a nut off the thread is held),
    and the expert's policy step there (1 after its first action)."""
    col = obs_columns(rollout["time_input"])
    o = rollout["next_obs"]
    before_success = ~np.maximum.accumulate(rollout["success"], axis=0)
    height = o[..., col["nut_position"][0] + 2] - o[..., col["bolt_position"][0] + 2]
    left = (nut_bolt.separation_height - height) / nut_bolt.pitch
    order = np.argsort(left[before_success], kind="stable")
    pick = lambda a: a[before_success][order].astype(np.float32)  # noqa: E731
    steps = np.broadcast_to(np.arange(1, left.shape[0] + 1)[:, None], left.shape)  # next_obs[t] is after step t + 1
    return {
        "step": steps[before_success][order].astype(np.int32),
        "arm": pick(o[..., slice(*col["arm_joints"])]),
        "finger": pick(rollout["fingers"]),
        "command": pick(rollout["command"]),
        "theta": pick(rollout["theta"]),
        "height": pick(height),
        "nut_pose": pick(rollout["nut_pose"]),
        "turns_left": pick(left),
    }


def expert_dataset(rollout: dict, gamma: float, device) -> dict[str, torch.Tensor]:
    """Flat (observation, action, discounted return-to-go) samples of the expert's episodes; the
    return is cut at the episode's end (the expert's episodes run to the time limit)."""
    r = torch.as_tensor(rollout["rewards"], dtype=torch.float64)
    ret = discounted_returns(r, torch.zeros_like(r, dtype=torch.bool), gamma).numpy()
    flat = lambda a: torch.as_tensor(a.reshape(-1, *a.shape[2:]), dtype=torch.float32, device=device)  # noqa: E731
    return {"obs": flat(rollout["obs"]), "actions": flat(rollout["actions"]), "returns": flat(ret)}
