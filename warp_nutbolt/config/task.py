"""Frozen configuration of the unscrewing task: variants, controller, reward, episodes, resets.

The reward's numbers are the paper's eqs. (1)-(11); where a printed equation contradicts its own
description, the field below holds our reading and `docs/reward.md` explains each choice.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from warp_nutbolt.config.sim import ConfigError


@dataclass(frozen=True)
class Variant:
    """How a training run handles the time limit (paper Sec. II-B, E)."""

    time_input: bool
    """The policy observes the remaining time (EL - CT) / EL."""
    time_reward: bool
    """The success bonus r_TL is scaled by the remaining time."""
    bootstrap_truncation: bool
    """PPO bootstraps the value at the time limit (partial-episode bootstrapping)."""


VARIANTS = {
    "ppo": Variant(time_input=False, time_reward=False, bootstrap_truncation=False),
    "rt-i": Variant(time_input=True, time_reward=False, bootstrap_truncation=False),
    "rt-r": Variant(time_input=False, time_reward=True, bootstrap_truncation=False),
    "rt-ir": Variant(time_input=True, time_reward=True, bootstrap_truncation=False),
    "peb": Variant(time_input=False, time_reward=False, bootstrap_truncation=True),
}

GATES = ("pre_separation", "post_separation")

REWARD_PRESETS = {
    # Eq. (1) as the paper sums it; our progress term off.
    "paper": {"bb1": 1.0, "bb2": 1.0, "im": 1.0, "nt1": 1.0, "nt2": 1.0, "b": 1.0, "s": 1.0, "tl": 1.0, "progress": 0.0},
    # Ours, for training (docs/reward.md): pays the nut's progress and success, never presence or
    # motion. r_BB1 (never positive) still guides the fingertips to the nut; r_BB2, r_IM and
    # r_NT1 are off: each paid per step for being near the nut or for moving the wrist, which
    # PPO learned to farm; the post-separation terms and r_TL pay for separating and holding at C.
    "progress": {"bb1": 1.0, "bb2": 0.0, "im": 0.0, "nt1": 0.0, "nt2": 1.0, "b": 1.0, "s": 1.0, "tl": 1.0, "progress": 1.0},
}

HELD_OVER_C_RADIUS = {"paper": 0.0, "progress": 0.005}
"""Each preset's `RewardParams.held_over_c_radius` [m]: the paper pays its post-separation terms
anywhere across; ours only within 5 mm of C's axis (success is judged within 2.5 mm)."""


@dataclass(frozen=True)
class ControllerParams:
    """Action scaling and the differential IK that turns actions into joint targets."""

    position_scale: float = 0.005
    """TCP displacement per policy step at |action| = 1 [m] (0.1 m/s at 20 Hz)."""
    rotation_scale: float = 0.15
    """TCP rotation per policy step at |action| = 1 [rad] (3 rad/s, just under the 180 deg/s joint limit)."""
    ik_damping: float = 0.02
    """Damped-least-squares lambda [m or rad]; keeps steps bounded near singularities."""
    hold_pose: bool = False
    """Solve each step for a TCP pose target kept per world, which the action moves, instead of
    for the action's twist alone: a first-order IK step misses a little of each motion, and
    without a target nothing corrects it, so the TCP drifts over many steps (docs/grip.md)."""


@dataclass(frozen=True)
class RewardParams:
    """Eqs. (1)-(11). Distances in metres; `docs/reward.md` gives the reasoning for each choice."""

    preset: str = "progress"
    """Which terms are summed, with what weight (REWARD_PRESETS): 'progress' (ours, the default
    for training) or 'paper' (eq. 1 exactly as before, with the readings below)."""
    progress_per_turn: float = 20.0
    """The progress term's pay per turn's worth of nut rise toward C (one pitch) [-], and as much
    per pitch of approach to C's vertical axis."""
    progress_xy_cap: float = 0.013
    """Distances of the nut from C's axis count up to this in the progress potential [m]."""
    held_over_c_radius: float | None = None
    """Beyond the paper: > 0 pays the post-separation terms (r_NT2, r_B, r_S, r_TL), which judge
    the nut by its height alone, only while it is this close to C's vertical axis [m]; 0 pays
    them anywhere (the paper). None: the preset's own (HELD_OVER_C_RADIUS). A CPU policy held
    the nut at C's height and carried it 130 mm aside, paid all the way (docs/reproduction.md)."""

    separation_band: float = 0.013
    """NU: the nut counts as unscrewed when it is within this z distance of target C (eq. 11) [m]."""
    success_z: float = 0.00075
    """Success: |z| distance of the nut to C below this [m] ..."""
    success_xy: float = 0.0025
    """... and xy distance below this [m]."""
    bb_xy_scale: float = 0.707
    bb_z_scale: float = 0.05
    bb_max_after_separation: bool = True
    """r_BB1/r_BB2 pay their maximum (0 and 1) once the nut has reached the separation point this
    episode, so a drop after unscrewing is not penalised twice (Sec. II-D)."""
    im_gate: str = "pre_separation"
    """When r_IM (ideal wrist/gripper motion) is active: 'pre_separation' (the unscrewing motion it
    describes) or 'post_separation' (eq. 4 as printed, multiplied by NU)."""
    im_near_nut_only: bool = False
    """Beyond the paper: pay r_IM only while the TCP is inside r_BB2's inner boundary. As printed,
    r_IM pays for turning and closing the gripper anywhere, which a CPU-scale run learned to farm
    in the air (docs/reproduction.md); True closes that loophole."""
    nt1_gate: str = "pre_separation"
    """When r_NT1 is active: 'pre_separation' (as described) or 'post_separation' (as printed)."""
    nt1_sign: float = -1.0
    """Sign of the log term in eq. 5: -1 makes r_NT1 grow as the nut approaches C (as described);
    +1 is the printed sign, which pays more the farther the nut is."""
    s_rotation_threshold: float = 0.1
    """r_S pays 6 when |R_z| (the z-rotation action, in [-1, 1]) is below this; printed 0.0 never holds."""
    tl_band: float = 0.005
    """r_TL pays when the nut's z distance to C is below this [m] (eq. 9)."""
    tl_bonus: float = 50.0
    wrist_flip_margin: float = 0.1
    """J_TH flips when the wrist joint comes within this of a joint limit [rad]."""

    @property
    def over_c_radius(self) -> float:
        """`held_over_c_radius`, or the preset's when it is None [m]."""
        return HELD_OVER_C_RADIUS[self.preset] if self.held_over_c_radius is None else self.held_over_c_radius


@dataclass(frozen=True)
class ResetParams:
    """Randomised start of every episode (uniform noise, seeded per world and episode)."""

    arm_joint_noise: float = 0.02
    """Half-width of the noise added to each arm joint of the start pose [rad]."""
    nut_turn_noise: float = 0.25
    """Half-width of the noise on the nut's start position along the thread [turns]."""


CURRICULUM_SOURCES = ("nut", "expert")
CURRICULUM_JUDGES = ("all", "on_thread")


@dataclass(frozen=True)
class CurriculumParams:
    """Start-state curriculum (beyond the paper): episodes start with the nut fewer turns from
    separation, one stage after another, and end at the paper's start. Off when `stages` is empty.
    Evaluation always starts from the paper's start state."""

    stages: tuple[float, ...] = ()
    """Most turns to separation at the start of each stage, easiest first. After the last stage:
    the paper's start."""
    source: str = "nut"
    """'nut': the arm in its start pose, the nut placed uniformly in [min_turns_left, stage] turns
    from separation. 'expert': the whole start state (arm joints, fingers, nut) drawn from the
    scripted expert's own episodes before its first success, among its states with at most
    `stage` turns to go (0: the nut already off the thread, held on its way up to C): the
    reverse curriculum of learning from demonstration states."""
    expert_episodes: int = 16
    """Expert episodes (seeded worlds) whose states make the 'expert' source's bank."""
    min_turns_left: float = 0.05
    advance_success: float = 0.8
    """Move to the next stage when the episodes that ended in an iteration, having started at the
    current stage, succeeded at least this often ..."""
    min_episodes: int = 16
    """... and at least this many of them ended in that iteration (episodes that started at the
    stage before, still running after an advance, are not counted: kernels/curriculum_count.py)."""
    new_band_share: float = 0.0
    """Past stage 0 ('expert' source), the share of starts drawn from the stage's new states
    alone (more turns to go than the stage before allowed), the rest from all its states: at a
    quarter turn most states are a free nut on its way to C, which the policy already carries
    there, and the held nut on the thread is what it must learn (docs/reproduction.md)."""
    judge: str = "all"
    """Which of a stage's episodes judge it: 'all', or 'on_thread': past stage 0, only those that
    started with the nut still on the thread (held or not), so that a stage whose starts are
    mostly a free nut on its way to C is not passed by lifting alone (docs/reproduction.md)."""
    final_replay_share: float = 0.0
    """At the paper's start, the last stage ('expert' source), the share of starts drawn from all
    of the expert's states instead: without them a run that reached the paper's start forgot the
    finish it had learned from them, the lift and carry to C (docs/reproduction.md)."""
    expert_time: bool = False
    """Start an episode drawn from the expert's states at the expert's own step there ('expert'
    source), not at step 0: the remaining time it observes, and the time limit it meets, are then
    those of an episode from the paper's start that got there as fast as the expert. At step 0 a
    policy learns to finish only with all of its time left, and from the paper's start it comes to
    the finish with much of it spent."""
    start_stage: int = 0
    """The stage the first episodes start at (0 .. len(stages), the last being the paper's start):
    a run that continues an earlier run's learner (`train --init-from`) need not repeat the stages
    that learner has passed."""

    @property
    def draws_expert_states(self) -> bool:
        """On, and drawing its starts from the scripted expert's states (a start bank)."""
        return bool(self.stages) and self.source == "expert"


@dataclass(frozen=True)
class FaultParams:
    """A world whose state is non-finite or beyond these bounds is reset and counted."""

    max_joint_speed: float = 50.0
    """Any arm or finger joint faster than this [rad/s or m/s] ..."""
    max_nut_distance: float = 1.0
    """... or the nut farther than this from its bolt [m]."""


@dataclass(frozen=True)
class TaskConfig:
    """The task on top of a `SimConfig`."""

    variant: str = "rt-ir"
    episode_length: int = 700
    """Policy steps per episode (paper: 700 steps at 20 Hz = 35 s)."""
    episode_length_range: tuple[int, int] | None = None
    """Draw each episode's length uniformly from [lo, hi] policy steps (beyond the paper: train for
    time limits other than one); None uses `episode_length` for every episode."""
    seed: int = 0
    terminate_on_success: bool = False
    """The paper's task has no terminal state but the limit; set True to end episodes on success."""
    auto_reset: bool = True
    """Reset finished worlds inside `step`. Recording and evaluation turn it off so that a finished
    world keeps its last state (it then stays put until `reset`)."""
    grasp_force: float = 1.0
    """Phase metric 'grasped': both fingers press on the nut with more than this [N]."""
    capacity_check_interval: int = 50
    """On CUDA, check the contact buffers for overflow every this many steps (one host sync)."""
    controller: ControllerParams = field(default_factory=ControllerParams)
    reward: RewardParams = field(default_factory=RewardParams)
    reset: ResetParams = field(default_factory=ResetParams)
    faults: FaultParams = field(default_factory=FaultParams)
    curriculum: CurriculumParams = field(default_factory=CurriculumParams)

    def __post_init__(self) -> None:
        validate_task(self)

    @property
    def time_input(self) -> bool:
        return VARIANTS[self.variant].time_input

    @property
    def time_reward(self) -> bool:
        return VARIANTS[self.variant].time_reward

    @property
    def bootstrap_truncation(self) -> bool:
        return VARIANTS[self.variant].bootstrap_truncation

    def replace(self, **changes) -> TaskConfig:
        return dataclasses.replace(self, **changes)


def validate_task(cfg: TaskConfig) -> None:
    """Raise ConfigError naming the field and its allowed values."""
    if cfg.variant not in VARIANTS:
        raise ConfigError(f"variant={cfg.variant!r} is not a variant; allowed: {', '.join(VARIANTS)}")
    if not isinstance(cfg.episode_length, int) or cfg.episode_length < 1:
        raise ConfigError(f"episode_length={cfg.episode_length!r} must be a positive integer (policy steps)")
    rng = cfg.episode_length_range
    if rng is not None and (len(rng) != 2 or not 1 <= rng[0] <= rng[1]):
        raise ConfigError(f"episode_length_range={rng!r} must be (lo, hi) with 1 <= lo <= hi policy steps")
    if cfg.capacity_check_interval < 1:
        raise ConfigError(f"capacity_check_interval={cfg.capacity_check_interval!r} must be at least 1")
    r = cfg.reward
    for name in ("im_gate", "nt1_gate"):
        if getattr(r, name) not in GATES:
            raise ConfigError(f"reward.{name}={getattr(r, name)!r} is not a gate; allowed: {', '.join(GATES)}")
    if r.preset not in REWARD_PRESETS:
        raise ConfigError(f"reward.preset={r.preset!r} is not a preset; allowed: {', '.join(REWARD_PRESETS)}")
    if r.progress_xy_cap < 0 or r.over_c_radius < 0:
        raise ConfigError(f"reward.progress_xy_cap={r.progress_xy_cap!r} and reward.held_over_c_radius={r.held_over_c_radius!r} must be >= 0 [m]")
    if r.progress_per_turn < 0:
        raise ConfigError(f"reward.progress_per_turn={r.progress_per_turn!r} must be >= 0")
    if r.nt1_sign not in (-1.0, 1.0):
        raise ConfigError(f"reward.nt1_sign={r.nt1_sign!r} must be -1.0 or 1.0")
    cu = cfg.curriculum
    lowest = 0.0 if cu.source == "expert" else cu.min_turns_left
    if any(t < lowest or (cu.source == "nut" and t == lowest) for t in cu.stages) or list(cu.stages) != sorted(cu.stages):
        raise ConfigError(
            f"curriculum.stages={list(cu.stages)!r} must rise, each above curriculum.min_turns_left={cu.min_turns_left} "
            "(source 'nut') or at least 0 (source 'expert': 0 is the expert's states between separation and success)"
        )
    if cu.source not in CURRICULUM_SOURCES:
        raise ConfigError(f"curriculum.source={cu.source!r}; allowed: {', '.join(CURRICULUM_SOURCES)}")
    if cu.judge not in CURRICULUM_JUDGES:
        raise ConfigError(f"curriculum.judge={cu.judge!r}; allowed: {', '.join(CURRICULUM_JUDGES)}")
    if not isinstance(cu.start_stage, int) or not 0 <= cu.start_stage <= len(cu.stages):
        raise ConfigError(f"curriculum.start_stage={cu.start_stage!r} must be a stage, 0 .. {len(cu.stages)} (len(stages): the paper's start)")
    if not 0.0 <= cu.new_band_share <= 1.0:
        raise ConfigError(f"curriculum.new_band_share={cu.new_band_share!r} must lie in [0, 1]")
    if cu.new_band_share > 0.0 and cu.source != "expert":
        raise ConfigError("curriculum.new_band_share needs curriculum.source='expert' (the bank of expert states it draws from)")
    if not 0.0 <= cu.final_replay_share < 1.0 or (cu.final_replay_share > 0.0 and not cu.draws_expert_states):
        raise ConfigError(f"curriculum.final_replay_share={cu.final_replay_share!r} must lie in [0, 1) and needs curriculum stages with source 'expert'")
    if cu.expert_time and not cu.draws_expert_states:
        raise ConfigError("curriculum.expert_time=true needs curriculum stages with source 'expert' (the expert's states it starts from)")
    if cu.expert_episodes < 1:
        raise ConfigError("curriculum.expert_episodes must be at least 1")
    if not 0.0 <= cu.advance_success <= 1.0 or cu.min_episodes < 1:
        raise ConfigError("curriculum.advance_success must lie in [0, 1] and curriculum.min_episodes be at least 1")
    c = cfg.controller
    if c.position_scale <= 0 or c.rotation_scale <= 0 or c.rotation_scale > math.pi:
        raise ConfigError("controller.position_scale must be > 0 and controller.rotation_scale in (0, pi]")
    if c.ik_damping <= 0:
        raise ConfigError(f"controller.ik_damping={c.ik_damping!r} must be > 0")
    if cfg.reset.arm_joint_noise < 0 or cfg.reset.nut_turn_noise < 0:
        raise ConfigError("reset.arm_joint_noise and reset.nut_turn_noise must be >= 0")


def target_point(sim_cfg, reward: RewardParams) -> tuple[float, float, float]:
    """Target C [m, world frame]: above the bolt's axis, one separation band above the height at
    which the last thread lets go. The one place it is computed (env, recorder, replay)."""
    x, y, z = sim_cfg.scene.bolt_position
    return (float(x), float(y), float(z + sim_cfg.nut_bolt.separation_height + reward.separation_band))

