"""The unscrewing task as a batched environment, on device, zero-copy with PyTorch.

`env.step(actions)` runs, per policy step and without host synchronisation on CUDA: the
differential-IK controller, `substeps` physics steps with min-jerk target blending, Newton's
contact sensor, the observation and reward kernels, episode bookkeeping, and a masked reset of
every world whose episode ended. After the first call the whole chain is one captured Warp graph.

Returned tensors are views of the environment's device buffers, overwritten by the next `step`
or `reset`: clone what you keep.
"""

from __future__ import annotations

import time

import newton
import numpy as np
import torch
import warp as wp
from newton.sensors import SensorContact

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.config.task import TaskConfig, target_point
from warp_nutbolt.io.checkpoint import assign_saved_arrays
from warp_nutbolt.kernels.controller import COMMANDS, blend_targets_kernel, dls_command_kernel
from warp_nutbolt.kernels.curriculum_count import UNKNOWN_START_KIND, count_stage_episodes_kernel, tag_started_episodes_kernel
from warp_nutbolt.kernels.episode import (
    LOG_NAMES,
    METRIC_NAMES,
    ResetSpec,
    advance_step_kernel,
    articulation_mask_kernel,
    count_nonfinite_actions_kernel,
    finish_step_kernel,
    reset_worlds_kernel,
)
from warp_nutbolt.kernels.jerk_limited import rest_profile_kernel, track_profile_kernel
from warp_nutbolt.kernels.observations import BASE_OBS_DIM, observe_kernel
from warp_nutbolt.kernels.reward import TERM_NAMES, latch_progress_kernel, reward_kernel
from warp_nutbolt.learners.ppo.vec_env import StepExtras
from warp_nutbolt.sim.captured_step import CapturedStep
from warp_nutbolt.sim.simulator import Simulator
from warp_nutbolt.tasks.kernel_specs import controller_spec, episode_spec, observation_spec, profile_spec, task_reward_spec
from warp_nutbolt.tasks.pose_target import PoseTarget
from warp_nutbolt.tasks.start_curriculum import StartCurriculum

GLOBAL_STATE_ARRAYS = ("log", "curriculum_turns", "reduction_overflow_seen")
"""The env's state arrays that are not per world: what a portable checkpoint keeps
(checkpoint.portable_resume_state)."""


class UnscrewEnv:
    """Batched nut-unscrewing task over `sim_cfg.worlds` worlds."""

    def __init__(self, sim_cfg: SimConfig, task_cfg: TaskConfig, start_bank: dict | None = None):
        """`start_bank`: the expert's states an expert-state curriculum starts from
        (experts/rollout.curriculum_start_bank; tasks/make_env.make_env builds it); needed exactly when
        the curriculum's source is the expert."""
        self.sim_cfg, self.task_cfg = sim_cfg, task_cfg
        sim = self.sim = Simulator(sim_cfg, observables=SensorContact.solver_observable_kinds)
        self.device = sim.device
        self.torch_device = torch.device("cpu" if self.device.is_cpu else f"cuda:{self.device.ordinal}")
        self.num_worlds = n = sim_cfg.worlds
        self.action_dim = COMMANDS
        self.obs_dim = BASE_OBS_DIM + (1 if task_cfg.time_input else 0)
        self._build_indices()
        with wp.ScopedDevice(self.device):
            self._build_sensor()
            self._build_specs(start_bank)
            self._build_buffers(n)
        self._step = CapturedStep(self._step_chain, self.device, sim_cfg.graph_capture)
        self._steps = 0

    # --- construction ---------------------------------------------------------------------

    def _build_indices(self) -> None:
        sim, scene, model = self.sim, self.sim.scene, self.sim.model
        lay = scene.layout
        qd_start = model.joint_qd_start.numpy()
        arm = lay.arm.joints
        n = self.num_worlds
        first_joint = np.arange(n) * lay.joints + arm[0]
        art_start = model.articulation_start.numpy()
        art = np.searchsorted(art_start, first_joint, side="right") - 1
        if not np.all(art_start[art] == first_joint):
            raise RuntimeError("scene layout mismatch: each world's articulation must start at its arm's first joint")
        self.index = {
            "arm_coords": sim.arm_coords(),
            "arm_dofs": sim.arm_dofs(),
            "finger_coords": sim.finger_coords(),
            "finger_dofs": sim.finger_dofs(),
            "housing": scene.body_index(lay.gripper.housing),
            "articulation": art.astype(np.int32),
        }
        # Within its articulation, the housing is the child of the mount joint; its Jacobian rows
        # follow from the joint's position in the articulation, the arm's columns from its DOFs.
        self.link_row = 6 * (lay.gripper.mount_joint - arm[0])
        self.arm_columns = np.array([qd_start[j] - qd_start[arm[0]] for j in arm], dtype=np.int32)
        self.world_origin = scene.world_origins().astype(np.float32)
        q = model.joint_q.numpy()
        self.start_command = np.concatenate(
            [q[self.index["arm_coords"]], q[self.index["finger_coords"][:, :1]]], axis=1
        ).astype(np.float32)

    def _build_sensor(self) -> None:
        scene = self.sim.scene
        lay = scene.layout
        fingers = np.stack([scene.body_index(b) for b in lay.gripper.fingers], axis=1).reshape(-1)
        self.sensor = SensorContact(
            self.sim.model,
            sensing_bodies=[int(b) for b in fingers],
            counterpart_bodies=[int(b) for b in scene.body_index(lay.nut_body)],
            measure_total=False,
            request_contact_attributes=False,
        )

    def _build_specs(self, start_bank: dict | None) -> None:
        sc, tc = self.sim_cfg, self.task_cfg
        robot = sc.robot
        target = wp.vec3(*target_point(sc, tc.reward))
        self.target = np.array(target)

        self.controller_spec = controller_spec(sc, tc, self.link_row)
        self.jerk_limited = robot.command_profile == "jerk-limited"
        self.profile_spec = profile_spec(sc)
        self.obs_spec = observation_spec(sc, tc)
        self.reward_spec = task_reward_spec(sc, tc)
        self.episode_spec = episode_spec(sc, tc, target)

        self.lower = wp.array(np.asarray(robot.joint_lower, dtype=np.float32))
        self.upper = wp.array(np.asarray(robot.joint_upper, dtype=np.float32))
        rs = ResetSpec()
        rs.seed = tc.seed
        rs.arm_noise = tc.reset.arm_joint_noise
        rs.nut_turn_noise = tc.reset.nut_turn_noise
        rs.length_min, rs.length_max = tc.episode_length_range or (tc.episode_length, tc.episode_length)
        rs.lower = self.lower
        rs.upper = self.upper
        self.curriculum = StartCurriculum(tc.curriculum, start_bank)
        self.curriculum.fill_reset_spec(rs)
        # Under the names checkpoints hold them (state_arrays) and the kernels are given them.
        self.curriculum_turns, self.stage_log, self.start_bank = self.curriculum.turns, self.curriculum.stage_log, self.curriculum.bank
        self.reset_spec = rs

    def _build_buffers(self, n: int) -> None:
        i32 = wp.int32
        self.idx = {k: wp.array(v, dtype=i32) for k, v in self.index.items()}
        self.arm_columns_wp = wp.array(self.arm_columns, dtype=i32)
        self.world_origin_wp = wp.array(self.world_origin, dtype=wp.vec3)
        self.start_command_wp = wp.array(self.start_command, dtype=float)
        model = self.sim.model
        self.jacobian = wp.zeros((model.articulation_count, model.max_joints_per_articulation * 6, model.max_dofs_per_articulation), dtype=float)
        self.joint_S_s = wp.zeros(model.joint_dof_count, dtype=wp.spatial_vector)
        self.articulation_world = wp.array(model.articulation_world.numpy(), dtype=i32)
        self.articulation_mask = wp.zeros(model.articulation_count, dtype=wp.bool)
        self.actions = wp.zeros((n, COMMANDS), dtype=float)
        self.applied_action = wp.zeros((n, COMMANDS), dtype=float)
        self.command = wp.array(self.start_command, dtype=float)
        self.command_start = wp.array(self.start_command, dtype=float)
        self.pose_target = PoseTarget(self.sim, self.command, self.idx["arm_coords"])
        # (q, v, a) of each command's jerk-limited profile (robot.command_profile), at rest.
        self.profile = wp.array(np.stack([self.start_command, np.zeros_like(self.start_command), np.zeros_like(self.start_command)], axis=-1), dtype=wp.vec3d)
        self.obs = wp.zeros((n, self.obs_dim), dtype=float)
        self.final_obs = wp.zeros((n, self.obs_dim), dtype=float)
        self.reward = wp.zeros(n, dtype=float)
        self.progress_potential_last = wp.zeros(n, dtype=float)
        self.terms = wp.zeros((n, len(TERM_NAMES)), dtype=float)
        self.metrics = wp.zeros((n, len(METRIC_NAMES)), dtype=float)
        self.terminated = wp.zeros(n, dtype=wp.bool)
        self.truncated = wp.zeros(n, dtype=wp.bool)
        self.fault = wp.zeros(n, dtype=wp.bool)
        self.done = wp.zeros(n, dtype=i32)
        self.no_worlds = wp.zeros(n, dtype=i32)
        self.step_count = wp.zeros(n, dtype=i32)
        self.episode_len = wp.full(n, self.task_cfg.episode_length, dtype=i32)
        self.separated = wp.zeros(n, dtype=i32)
        self.wrist_direction = wp.full(n, -1, dtype=i32)
        self.episode_index = wp.full(n, -1, dtype=i32)
        self.nut_pos = wp.zeros(n, dtype=wp.vec3)
        self.tcp_pos = wp.zeros(n, dtype=wp.vec3)
        self.log = wp.zeros(len(LOG_NAMES), dtype=i32)
        # The curriculum stage (its most turns to go) each world's episode started at; -2 is none
        # until the first reset.
        self.episode_stage_turns = wp.full(n, -2.0, dtype=float)
        self.start_kind = wp.full(n, UNKNOWN_START_KIND, dtype=i32)
        self.succeeded = wp.zeros(n, dtype=i32)

        t = wp.to_torch
        self.actions_t = t(self.actions)
        self.obs_t, self.final_obs_t = t(self.obs), t(self.final_obs)
        self.reward_t, self.terminated_t, self.truncated_t = t(self.reward), t(self.terminated), t(self.truncated)
        terms, metrics, log = t(self.terms), t(self.metrics), t(self.log)
        self.extras = StepExtras(
            final_obs=self.final_obs_t,
            reward_terms={name: terms[:, k] for k, name in enumerate(TERM_NAMES)},
            metrics={name: metrics[:, k] for k, name in enumerate(METRIC_NAMES)},
            counters={name: log[k] for k, name in enumerate(LOG_NAMES)},
            fault=t(self.fault),
            episode_step=t(self.step_count),
            episode_length=t(self.episode_len),
        )

    # --- the step chain ---------------------------------------------------------------------

    def _observe(self, zero_forces: wp.array) -> None:
        sim, i = self.sim, self.idx
        wp.launch(
            observe_kernel,
            dim=self.num_worlds,
            inputs=[
                self.obs_spec,
                sim.state_0.body_q,
                sim.state_0.joint_q,
                sim.indices.nut_body,
                i["housing"],
                i["arm_coords"],
                i["finger_coords"],
                self.world_origin_wp,
                self.sensor.force_matrix,
                zero_forces,
                self.applied_action,
                self.step_count,
                self.episode_len,
            ],
            outputs=[self.obs, self.nut_pos, self.tcp_pos, self.wrist_direction],
        )

    def _reset_flagged(self) -> None:
        """Re-randomise the worlds flagged in `self.done`, then observe."""
        sim, i = self.sim, self.idx
        wp.launch(
            tag_started_episodes_kernel,
            dim=self.num_worlds,
            inputs=[self.done, self.curriculum_turns],
            outputs=[self.episode_stage_turns, self.start_kind, self.succeeded],
        )
        wp.launch(
            reset_worlds_kernel,
            dim=self.num_worlds,
            inputs=[
                self.reset_spec,
                sim.thread.spec,
                self.done,
                self.start_command_wp,
                i["arm_coords"],
                i["arm_dofs"],
                i["finger_coords"],
                i["finger_dofs"],
                sim.indices.nut_coord,
                sim.indices.nut_dof,
                sim.indices.bolt_position,
            ],
            outputs=[
                self.episode_index,
                sim.state_0.joint_q,
                sim.state_0.joint_qd,
                sim.control.joint_target_q,
                self.command,
                self.command_start,
                self.applied_action,
                self.step_count,
                self.episode_len,
                self.separated,
                self.wrist_direction,
                sim.thread.engaged,
                sim.thread.thread_angle,
                self.start_kind,
            ],
        )
        if self.jerk_limited:
            wp.launch(rest_profile_kernel, dim=self.num_worlds, inputs=[self.done, self.command], outputs=[self.profile])
        if self.task_cfg.controller.hold_pose:
            self.pose_target.forget(self.done)
        sim.after_reset(self.done)
        wp.launch(articulation_mask_kernel, dim=len(self.articulation_mask), inputs=[self.done, self.articulation_world], outputs=[self.articulation_mask])
        newton.eval_fk(sim.model, sim.state_0.joint_q, sim.state_0.joint_qd, sim.state_0, mask=self.articulation_mask)
        self._observe(self.done)
        wp.launch(
            latch_progress_kernel,
            dim=self.num_worlds,
            inputs=[self.done, self.reward_spec, self.nut_pos, self.episode_spec.target],
            outputs=[self.progress_potential_last],
        )

    def _blend(self, k: int) -> None:
        if self.jerk_limited:
            wp.launch(
                track_profile_kernel,
                dim=self.num_worlds,
                inputs=[self.profile_spec, self.command, self.idx["arm_coords"], self.idx["finger_coords"]],
                outputs=[self.profile, self.sim.control.joint_target_q],
            )
            return
        s = float(k + 1) / self.sim_cfg.substeps
        wp.launch(
            blend_targets_kernel,
            dim=self.num_worlds,
            inputs=[s, self.command_start, self.command, self.idx["arm_coords"], self.idx["finger_coords"]],
            outputs=[self.sim.control.joint_target_q],
        )

    def _step_chain(self) -> None:
        self._before_physics()
        self.sim.policy_step(before_substep=self._blend)
        self._after_physics()

    def _before_physics(self) -> None:
        """Actions -> joint commands (differential IK, clipping)."""
        sim, i, n = self.sim, self.idx, self.num_worlds
        wp.launch(count_nonfinite_actions_kernel, dim=(n, COMMANDS), inputs=[self.actions], outputs=[self.log])
        newton.eval_jacobian(sim.model, sim.state_0, self.jacobian, joint_S_s=self.joint_S_s)
        commanded_body_q = self.pose_target.commanded_body_q() if self.task_cfg.controller.hold_pose else sim.state_0.body_q
        wp.launch(
            dls_command_kernel,
            dim=n,
            inputs=[
                self.controller_spec,
                self.jacobian,
                i["articulation"],
                self.arm_columns_wp,
                i["housing"],
                sim.state_0.body_q,
                sim.model.body_com,
                commanded_body_q,
                self.actions,
                self.lower,
                self.upper,
            ],
            outputs=[self.command, self.command_start, self.applied_action, self.pose_target.position, self.pose_target.rotation, self.pose_target.taken],
        )

    def _after_physics(self) -> None:
        """Contact sensor, observation, reward, episode bookkeeping and masked resets."""
        sim, i, n = self.sim, self.idx, self.num_worlds
        self.sensor.update(sim.state_0, sim.contacts, observables=sim.observables)
        wp.launch(advance_step_kernel, dim=n, inputs=[self.step_count])
        self._observe(self.no_worlds)
        wp.launch(
            reward_kernel,
            dim=n,
            inputs=[
                self.reward_spec,
                self.nut_pos,
                self.tcp_pos,
                self.episode_spec.target,
                self.applied_action,
                self.wrist_direction,
                self.separated,
                self.step_count,
                self.episode_len,
            ],
            outputs=[self.progress_potential_last, self.terms, self.reward],
        )
        wp.launch(
            finish_step_kernel,
            dim=n,
            inputs=[
                self.episode_spec,
                self.obs_dim,
                sim.state_0.joint_q,
                sim.state_0.joint_qd,
                i["arm_coords"],
                i["arm_dofs"],
                self.nut_pos,
                self.tcp_pos,
                self.step_count,
                self.episode_len,
                self.obs,
            ],
            outputs=[
                self.reward,
                self.terms,
                self.separated,
                self.final_obs,
                self.terminated,
                self.truncated,
                self.fault,
                self.done,
                self.metrics,
                self.log,
            ],
        )
        if self.task_cfg.auto_reset:
            wp.launch(
                count_stage_episodes_kernel,
                dim=n,
                inputs=[self.done, self.metrics, self.sim.thread.engaged, self.curriculum_turns, self.episode_stage_turns],
                outputs=[self.start_kind, self.succeeded, self.stage_log],
            )
            self._reset_flagged()

    # --- public API -------------------------------------------------------------------------

    def reset(self, mask=None) -> torch.Tensor:
        """Reset all worlds (or those where the bool `mask` [N] is true); return the observation."""
        flags = np.ones(self.num_worlds, dtype=np.int32)
        if mask is not None:
            m = torch.as_tensor(mask).detach().to("cpu").numpy()
            if m.shape != (self.num_worlds,):
                raise ValueError(f"reset mask has shape {tuple(m.shape)}; expected ({self.num_worlds},)")
            flags = m.astype(bool).astype(np.int32)
        self.done.assign(flags)
        with wp.ScopedDevice(self.device):
            self._reset_flagged()
        return self.obs_t

    def stagger_episodes(self, rng: np.random.Generator) -> torch.Tensor:
        """Reset every world, then start its episode `rng.integers(0, limit)` steps into its time
        limit (the episode then lasts the rest of it); return the observation, whose remaining
        time says so."""
        self.reset()
        self.step_count.assign(rng.integers(0, self.episode_len.numpy()).astype(np.int32))
        with wp.ScopedDevice(self.device):
            self._observe(self.done)
        return self.obs_t

    def step(self, actions: torch.Tensor):
        """Advance every world one policy step; return (obs, reward, terminated, truncated, extras:
        a StepExtras, learners/ppo/vec_env.py)."""
        if not isinstance(actions, torch.Tensor) or tuple(actions.shape) != (self.num_worlds, self.action_dim):
            got = tuple(actions.shape) if hasattr(actions, "shape") else type(actions).__name__
            raise ValueError(f"actions must be a torch tensor of shape ({self.num_worlds}, {self.action_dim}); got {got}")
        self.actions_t.copy_(actions)
        with wp.ScopedDevice(self.device):
            if not self.device.is_cpu:
                # Warp's stream must see torch's copy, and torch must see the results.
                wp.get_stream().wait_stream(wp.stream_from_torch(torch.cuda.current_stream(self.torch_device)))
            self._step()
            if not self.device.is_cpu:
                wp.stream_from_torch(torch.cuda.current_stream(self.torch_device)).wait_stream(wp.get_stream())
        self.sim.physics_steps += self.sim_cfg.substeps
        self._steps += 1
        if self.device.is_cpu or self._steps % self.task_cfg.capacity_check_interval == 0:
            self.sim.check_capacity()
        return self.obs_t, self.reward_t, self.terminated_t, self.truncated_t, self.extras

    @property
    def curriculum_stages(self) -> int:
        """Stages of the start-state curriculum, the paper's start included (1 when it is off)."""
        return self.curriculum.stages

    @property
    def curriculum_stage(self) -> int:
        return self.curriculum.stage

    def set_curriculum_stage(self, stage: int) -> None:
        """Start later episodes at `stage` (0 easiest; `curriculum_stages - 1` is the paper's start)."""
        self.curriculum.set_stage(stage)

    def end_iteration(self, episodes: int, success_rate: float | None, sum_over_ranks=None) -> dict:
        """The VecEnv's end of an iteration: the curriculum judges the episodes that started at its
        stage (start_curriculum.py); `episodes` and `success_rate`, which count every ended
        episode, are not what it judges by."""
        return self.curriculum.end_iteration(sum_over_ranks)

    def load_state(self, arrays: dict) -> None:
        """Restore `state_arrays()` from a checkpoint; the curriculum's stage follows the restored
        `curriculum_turns`."""
        assign_saved_arrays(self.state_arrays(), self.curriculum.widen_saved_log(arrays))
        self.curriculum.restore_stage()

    @property
    def graph_captured(self) -> bool:
        return self._step.captured

    @property
    def policy_dt(self) -> float:
        return self.sim_cfg.policy_dt

    def state_arrays(self) -> dict:
        """Every device array the next `step` reads that a `step` writes: what a checkpoint saves
        so that training resumes exactly (restore with `.assign`, which keeps the graph's pointers)."""
        arrays = self.sim.state_arrays()
        for name in ("command", "command_start", "applied_action", "step_count", "episode_len", "separated", "wrist_direction", "episode_index", "obs", "log", "progress_potential_last", "curriculum_turns",
                     "episode_stage_turns", "start_kind", "succeeded", "stage_log"):
            arrays[name] = getattr(self, name)
        if self.jerk_limited:  # only then: checkpoints of min-jerk runs keep the arrays they had
            arrays["profile"] = self.profile
        if self.task_cfg.controller.hold_pose:  # likewise
            arrays.update(self.pose_target.arrays())
        return arrays

    def time_task_kernels(self, steps: int) -> float:
        """Seconds for `steps` replays of everything in `step` but the physics (benchmarks only:
        it advances episode counters and may reset worlds)."""
        with wp.ScopedDevice(self.device):
            with wp.ScopedCapture() as capture:
                self._before_physics()
                self._after_physics()
            wp.capture_launch(capture.graph)
            wp.synchronize_device(self.device)
            start = time.perf_counter()
            for _ in range(steps):
                wp.capture_launch(capture.graph)
            wp.synchronize_device(self.device)
            return time.perf_counter() - start

    @property
    def term_names(self) -> tuple[str, ...]:
        return TERM_NAMES
