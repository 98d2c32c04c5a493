"""Record episodes to episode files: a trained policy (deterministic actions) or the scripted demo."""

from __future__ import annotations

import dataclasses
import datetime
from pathlib import Path

import numpy as np

from warp_nutbolt.evaluation.distances import table_distances, tcp_position
from warp_nutbolt.evaluation.turn_counter import TurnCounter
from warp_nutbolt.io.episode_file import DISTANCE_NAMES, write_episode


class IncompatibleCheckpoint(ValueError):
    """A checkpoint this version's env cannot run (its policy observes another layout)."""


class FrameRecorder:
    """Copies the chosen worlds' poses and joints to the host once per policy step."""

    def __init__(self, sim, target: np.ndarray, band: float):
        self.sim, self.target, self.band = sim, np.asarray(target), band
        lay = sim.scene.layout
        worlds = sim.cfg.worlds
        self.bodies = (np.arange(worlds)[:, None] * lay.bodies + np.arange(lay.bodies)[None]).astype(np.int64)
        self.origin = sim.scene.world_origins()
        self.coords = np.concatenate([sim.arm_coords(), sim.finger_coords()], axis=1)
        self.housing, self.nut = lay.gripper.housing, lay.nut_body
        self.turns = TurnCounter(sim.nut_pose())
        self.frames = {"body_q": [], "joint_q": [], "targets": [], "nut_turns": [], "on_thread": []}

    def capture(self, targets: np.ndarray) -> None:
        q = self.sim.state_0.body_q.numpy()[self.bodies].astype(np.float64)
        q[..., :3] -= self.origin[:, None, :]
        self.frames["body_q"].append(q.astype(np.float32))
        self.frames["joint_q"].append(self.sim.state_0.joint_q.numpy()[self.coords])
        # A copy: on the CPU `wp.array.numpy()` is a view of the live command buffer, so keeping it
        # would leave every frame holding the last command.
        self.frames["targets"].append(np.array(targets, dtype=np.float32, copy=True))
        self.turns.update(self.sim.nut_pose())
        self.frames["nut_turns"].append(self.turns.turns.copy())
        self.frames["on_thread"].append(self.sim.thread.engaged.numpy().astype(np.int8))

    def arrays(self) -> dict:
        out = {k: np.stack(v, axis=1) for k, v in self.frames.items()}  # [K, F+1, ...]
        body_q = out["body_q"].astype(np.float64)
        tcp = tcp_position(body_q[:, :, self.housing], self.sim.cfg.gripper.tcp_offset)
        out["distances"] = table_distances(body_q[:, :, self.nut, :3], tcp, self.target, self.band).astype(np.float32)
        out["time"] = np.arange(out["body_q"].shape[1]) * self.sim.cfg.policy_dt
        return out


def _metadata(sim_cfg, task_cfg, target, controller: str, seed: int, sim, separation_band: float, **extra) -> dict:
    return {
        "controller": controller,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "seed": seed,
        "policy_dt": sim_cfg.policy_dt,
        "sim_config": dataclasses.asdict(sim_cfg),
        "task_config": dataclasses.asdict(task_cfg) if task_cfg is not None else None,
        "body_labels": [lab.split("/")[-1] for lab in sim.model.body_label[: sim.scene.layout.bodies]],
        "nut_body": sim.scene.layout.nut_body,
        "housing_body": sim.scene.layout.gripper.housing,
        "distance_names": list(DISTANCE_NAMES),
        "target": [float(x) for x in target],
        "separation_band": float(separation_band),
        "separation_height": sim_cfg.nut_bolt.separation_height,
        **extra,
    }


def _record_env(env, act, out: Path, seed: int, steps: int | None, controller: str, progress=None, **meta) -> Path:
    """Play `act(obs) -> actions` in `env` (auto-reset off) for one episode and write the file;
    `progress(step, steps)`, if given, is called after every policy step."""
    from warp_nutbolt.kernels.episode import METRIC_NAMES
    from warp_nutbolt.kernels.reward import TERM_NAMES

    rec = FrameRecorder(env.sim, env.target, env.task_cfg.reward.separation_band)
    obs = env.reset()
    rec.capture(env.command.numpy())
    actions, terms, metrics = [], [], []
    total = steps or env.task_cfg.episode_length
    for step in range(1, total + 1):
        obs, _, _, _, extras = env.step(act(obs))
        rec.capture(env.command.numpy())
        actions.append(env.applied_action.numpy().copy())
        terms.append(env.terms.numpy().copy())
        metrics.append(env.metrics.numpy().copy())
        if progress is not None:
            progress(step, total)
    arrays = rec.arrays()
    arrays["actions"] = np.stack(actions, axis=1)
    arrays["reward_terms"] = np.stack(terms, axis=1)
    arrays["metrics"] = np.stack(metrics, axis=1)
    meta = _metadata(
        env.sim_cfg, env.task_cfg, env.target, controller, seed, env.sim, env.task_cfg.reward.separation_band,
        term_names=list(TERM_NAMES), metric_names=list(METRIC_NAMES), **meta,
    )
    return write_episode(out, meta, arrays)


def evaluation_overrides(env_overrides: dict, episode_length: int | None, start_turns: float | None = None) -> dict:
    """A run's env settings for evaluation: recorded worlds keep their last state, every trial
    has one stated time limit, and every trial starts from the paper's start state, whatever
    start-state curriculum the run trained with. `start_turns` instead starts each trial from
    one of the scripted expert's own states with at most that many turns to separation (the
    curriculum's 'expert' source, one stage): a diagnostic of where a policy fails, not a
    Table I result."""
    overrides = dict(env_overrides)
    overrides["auto_reset"] = False
    if episode_length is not None:
        overrides["episode_length"] = episode_length
    overrides.pop("episode_length_range", None)
    trained = overrides.pop("curriculum", None) or {}
    if start_turns is not None:
        from warp_nutbolt.config.task import CurriculumParams

        episodes = trained.get("expert_episodes", CurriculumParams.expert_episodes)
        overrides["curriculum"] = {"stages": [float(start_turns)], "source": "expert", "expert_episodes": episodes}
    return overrides


def policy_env(
    checkpoint: Path, state: dict, trials: int, seed: int, device: str = "cpu", episode_length: int | None = None,
    start_turns: float | None = None, thread: str | None = None,
):  # fmt: skip
    """The evaluation env of a loaded checkpoint (`trials` worlds, trial i seeded `seed + i`,
    `evaluation_overrides`, on `thread` or the run's thread model) and its policy's mean action
    there; returns (env, act, train config).
    Refuses a policy that observes another layout than this version's variant."""
    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.tasks.make_env import make_env

    cfg = TrainConfig.from_dict(state["config"])
    overrides = evaluation_overrides(cfg.env_overrides, episode_length, start_turns)
    env = make_env(device=device, worlds=trials, variant=cfg.variant, thread=thread or cfg.thread, seed=seed, **overrides)
    agent = load_policy_agent(checkpoint, state, cfg, env)
    # batch_invariant: trial i acts exactly as it would alone.
    return env, lambda obs: agent.act_deterministic(obs, batch_invariant=True), cfg


def load_policy_agent(checkpoint: Path, state: dict, cfg, env):
    """The checkpoint's learner (actor, critic and normalisers) for `env`, its train config
    `cfg`. Refuses a policy that observes another layout than this version's variant."""
    from warp_nutbolt.io.checkpoint import policy_observation_size
    from warp_nutbolt.learners.ppo.agent import PPOAgent

    agent = PPOAgent(cfg.ppo, env.obs_dim, env.action_dim, env.torch_device)
    saved_dim = policy_observation_size(state)
    if saved_dim != env.obs_dim:
        raise IncompatibleCheckpoint(
            f"{checkpoint}: the policy observes {saved_dim} values but this version's {cfg.variant} observation has "
            f"{env.obs_dim} (the wrist direction was added); evaluate it with the version that trained it, or retrain"
        )
    agent.load_state_dict(state["agent"])
    return agent


def record_policy(
    checkpoint: Path, out: Path, trials: int = 10, seed: int = 0, device: str = "cpu", steps: int | None = None, episode_length: int | None = None,
    state: dict | None = None, start_turns: float | None = None, thread: str | None = None, progress=None,
) -> Path:
    """Play the checkpoint's policy (its mean action) for one episode in `trials` worlds; trial i
    starts as an env seeded `seed + i` would. `episode_length` evaluates at another time limit
    than the one trained for (the remaining-time input and r_TL then use it). Every trial has
    the same limit: a policy trained on a range of limits is evaluated at `episode_length`,
    by default the config's (the range's upper end when `train` set it). `state`: the
    checkpoint already loaded (eval has read it to tell the task). `start_turns`: see
    `evaluation_overrides`."""
    from warp_nutbolt.io.checkpoint import load_checkpoint

    state = state if state is not None else load_checkpoint(checkpoint)
    env, act, cfg = policy_env(checkpoint, state, trials, seed, device, episode_length, start_turns, thread)
    return _record_env(env, act, out, seed, steps, "policy", progress, checkpoint=str(checkpoint), variant=cfg.variant, start_turns=start_turns)


def record_expert(
    out: Path, trials: int = 10, seed: int = 0, device: str = "cpu", steps: int | None = None, episode_length: int | None = None,
    variant: str = "rt-ir", thread: str = "helix", start_turns: float | None = None, progress=None, **env_overrides,
) -> Path:  # fmt: skip
    """Play the scripted expert (`warp_nutbolt.experts.unscrew_expert`) through the task's action interface,
    trials as in `record_policy`."""
    from warp_nutbolt.experts.unscrew_expert import PushUnscrewExpert
    from warp_nutbolt.tasks.make_env import make_env

    overrides = evaluation_overrides(env_overrides, episode_length, start_turns)
    env = make_env(device=device, worlds=trials, variant=variant, thread=thread, seed=seed, **overrides)
    expert = PushUnscrewExpert(env)
    expert.reset()
    return _record_env(env, expert.act, out, seed, steps, "expert", progress, variant=variant, start_turns=start_turns)


def record_scripted(out: Path, worlds: int = 1, grasps: int = 3, device: str = "cpu", thread: str = "helix") -> Path:
    """Play the scripted demo (grasp, turn, release, re-grasp) and record it."""
    from warp_nutbolt.config.sim import SimConfig
    from warp_nutbolt.config.task import RewardParams, target_point
    from warp_nutbolt.experts.demo import DemoPlan, ScriptedUnscrew
    from warp_nutbolt.sim.simulator import Simulator

    sim = Simulator(SimConfig(worlds=worlds, device=device, thread=thread))
    band = RewardParams().separation_band
    target = np.asarray(target_point(sim.cfg, RewardParams()))
    rec = FrameRecorder(sim, target, band)
    script = ScriptedUnscrew(sim, DemoPlan(grasps=grasps))
    start = np.concatenate([script.above, [script.plan.open_target]])
    rec.capture(np.repeat(start[None], worlds, axis=0).astype(np.float32))
    script.run(on_frame=lambda q, finger: rec.capture(np.repeat(np.concatenate([q, [finger]])[None], worlds, axis=0)))
    meta = _metadata(sim.cfg, None, target, "scripted", 0, sim, band, grasps=grasps)
    return write_episode(out, meta, rec.arrays())
