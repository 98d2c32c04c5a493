"""A trained policy as a file the robot's computer runs without this package: the actor's mean
action with the observation normalisation inside one graph (TorchScript or ONNX), and beside it a
JSON spec of what goes in and what comes out.

The graph maps an observation batch [N, obs_dim] (float32, laid out as the spec's `observation`
lists it) to the mean action [N, 7] (float32). The env clips each action to [-1, 1] before its
controller reads it; the graph does not, so that it returns exactly what the policy asks for.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import torch
from torch import nn

from warp_nutbolt.io.atomic_write import atomic_file, write_json_atomic
from warp_nutbolt.io.checkpoint import CheckpointError, load_checkpoint, policy_observation_size
from warp_nutbolt.kernels.controller import COMMANDS
from warp_nutbolt.kernels.observations import OBS_FIELDS, TIME_FIELD

EXPORT_FORMATS = ("onnx", "torchscript")

SPEC_FORMAT = "warp_nutbolt.policy_spec"
SPEC_VERSION = 1

OBSERVATION_MEANING = {
    "nut_position": ("m", "nut centre in the robot base frame (x, y, z)"),
    "nut_quaternion": ("-", "nut orientation, xyzw with w >= 0"),
    "bolt_position": ("m", "bolt base in the robot base frame (x, y, z)"),
    "bolt_quaternion": ("-", "bolt orientation, xyzw with w >= 0"),
    "arm_joints": ("rad", "UR5e joint angles 1-6 as measured"),
    "finger_opening": ("m", "each finger's distance from the gripper's centre line (half the Hand-E's opening)"),
    "tcp_position": ("m", "tool centre point (between the pads) in the robot base frame"),
    "tcp_quaternion": ("-", "tool orientation, xyzw with w >= 0 (tool z along the fingers)"),
    "finger_force_pos_y": ("N", "contact force of the nut on the +y finger, robot base frame"),
    "finger_force_neg_y": ("N", "contact force of the nut on the -y finger, robot base frame"),
    "previous_action": ("-", "the action of the previous policy step, each in [-1, 1]"),
    "wrist_direction": ("-", "+1 or -1: the direction joint 6 turns in, flipped at its joint limits (eq. 10's JT)"),
    "remaining_time": ("-", "(episode length - current step) / episode length, from 1 at the start to 0 at the limit"),
}
"""Unit and meaning of each observation field (kernels/observations.py writes them)."""


class ExportedPolicy(nn.Module):
    """Normalise the observation as training did, then the actor's mean MLP."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor, clip: float, actor_mean: nn.Sequential):
        super().__init__()
        self.register_buffer("obs_mean", mean.to(torch.float32))
        self.register_buffer("obs_std", std.to(torch.float32))
        self.clip = float(clip)
        self.actor = actor_mean

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        z = torch.clamp((observation - self.obs_mean) / self.obs_std, -self.clip, self.clip)
        return self.actor(z)


def _agent(state: dict):
    """The checkpoint's PPOAgent on the CPU, and its training config."""
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.agent import PPOAgent

    cfg = TrainConfig.from_dict(state["config"])
    if cfg.task != "nut":
        raise CheckpointError(f"the checkpoint's task is {cfg.task!r}; export-policy exports policies of the nut task")
    agent = PPOAgent(cfg.ppo, policy_observation_size(state), COMMANDS, torch.device("cpu"))
    agent.load_state_dict(state["agent"])
    agent.eval()
    return agent, cfg


def exported_policy(state: dict) -> tuple[ExportedPolicy, object]:
    """The graph to export from a loaded checkpoint (`checkpoint.load_checkpoint`), and its config."""
    agent, cfg = _agent(state)
    dim = policy_observation_size(state)
    if cfg.ppo.normalize_obs:
        norm = agent.norm
        mean, std, clip = norm.mean, torch.sqrt(norm.var + 1e-8), norm.clip
    else:
        mean, std, clip = torch.zeros(dim), torch.ones(dim), math.inf
    return ExportedPolicy(mean, std, clip, agent.actor.mean).eval(), cfg


def policy_spec(cfg, obs_dim: int, checkpoint: Path, fmt: str) -> dict:
    """What the exported graph reads and returns, at what rate, and the robot limits it trained under."""
    from warp_nutbolt.tasks.make_env import env_configs

    sim, task = env_configs(device="cpu", worlds=1, variant=cfg.variant, thread=cfg.thread, seed=cfg.seed, **cfg.env_overrides)
    fields = OBS_FIELDS + ((TIME_FIELD,) if task.time_input else ())
    observation, at = [], 0
    for name, size in fields:
        unit, meaning = OBSERVATION_MEANING[name]
        observation.append({"name": name, "columns": [at, at + size], "unit": unit, "meaning": meaning})
        at += size
    if at != obs_dim:
        raise CheckpointError(
            f"{checkpoint}: the policy observes {obs_dim} values but this version's {cfg.variant} observation has {at}; "
            "export it with the version that trained it"
        )
    ctrl, robot, grip = task.controller, sim.robot, sim.gripper
    action = [
        *({"name": f"tcp_{a}", "unit": "-", "meaning": f"TCP displacement along base {a}: x {ctrl.position_scale} m per step"} for a in "xyz"),
        *({"name": f"tcp_r{a}", "unit": "-", "meaning": f"TCP rotation about base {a}: x {ctrl.rotation_scale} rad per step"} for a in "xyz"),
        {"name": "grip", "unit": "-", "meaning": f"finger opening target (a + 1) / 2 x {grip.stroke_per_finger} m per finger; -1 closed, +1 open"},
    ]
    sha = hashlib.sha256(Path(checkpoint).read_bytes()).hexdigest()
    return {
        "format": SPEC_FORMAT,
        "version": SPEC_VERSION,
        "graph_format": fmt,
        "checkpoint": Path(checkpoint).name,
        "checkpoint_sha256": sha,
        "variant": cfg.variant,
        "input": {"name": "observation", "shape": ["batch", obs_dim], "dtype": "float32"},
        "output": {"name": "action", "shape": ["batch", len(action)], "dtype": "float32"},
        "observation": observation,
        "observation_normalisation": "inside the graph" if cfg.ppo.normalize_obs else "none",
        "time_input": bool(task.time_input),
        "action": action,
        "action_range": [-1.0, 1.0],
        "action_clipping": "the graph returns the mean action unclipped; clip each to [-1, 1] as the env does",
        "policy_rate_hz": 1.0 / sim.policy_dt,
        "episode_length_steps": task.episode_length,
        "time_limit_s": task.episode_length * sim.policy_dt,
        "frame": "robot base frame; positions in m, angles in rad, quaternions xyzw",
        "robot_limits": {
            "joint_lower_rad": list(robot.joint_lower),
            "joint_upper_rad": list(robot.joint_upper),
            "joint_velocity_limit_rad_s": robot.velocity_limit,
            "joint_effort_limit_nm": list(robot.effort_limit),
            "finger_stroke_m": grip.stroke_per_finger,
            "finger_speed_m_s": grip.finger_speed,
            "grip_force_n": grip.grip_force,
        },
    }


def export_policy(checkpoint: Path, fmt: str, out: Path) -> tuple[Path, Path]:
    """Write the policy graph to `out` and its spec beside it (`out` plus `.json`); both atomically."""
    if fmt not in EXPORT_FORMATS:
        raise ValueError(f"format {fmt!r} unknown; allowed: {', '.join(EXPORT_FORMATS)}")
    state = load_checkpoint(checkpoint)
    module, cfg = exported_policy(state)
    obs_dim = policy_observation_size(state)
    spec = policy_spec(cfg, obs_dim, checkpoint, fmt)
    example = torch.zeros(2, obs_dim)
    out = Path(out)
    if fmt == "onnx":
        try:
            import onnx  # noqa: F401  (torch's exporter needs it)
        except ImportError:
            raise CheckpointError("ONNX export needs the onnx package: pip install 'warp-nutbolt[onnx]'") from None
    with torch.no_grad(), atomic_file(out, "wb") as f:
        if fmt == "torchscript":
            torch.jit.save(torch.jit.trace(module, example), f)
        else:
            torch.onnx.export(
                module, (example,), f, input_names=["observation"], output_names=["action"],
                dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}}, dynamo=False,
            )  # fmt: skip
    spec_path = out.with_name(out.name + ".json")
    write_json_atomic(spec_path, spec)
    return out, spec_path
