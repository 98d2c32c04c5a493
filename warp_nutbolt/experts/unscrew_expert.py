"""A scripted expert that unscrews the nut within the paper's 35 s, through the policy's actions.

It drives the same 7-D action interface and controller as a learned policy (TCP twist through
the differential IK, gripper command), closed loop on the observation alone, batched over worlds
in torch. No state is written into the simulator: it is the proof that the task is solvable in
time, a regression test of the physics, and a source of start states for the curriculum.

The wrist's rotation is finite, so grasp-turn-release cycles cannot finish 9.5 turns in 700 steps
(docs/reward.md). The expert instead turns the nut the way the paper's Fig. 3 (II) shows: with the
fingers closed into one block at the nut's height, the tool centre orbits the bolt and the block
pushes the hex corners round, the tool's orientation held fixed (no wrist travel). With
`grasp_turns_left` turns to go it lifts clear, opens, aligns the pads with two flats, grasps,
turns the rest with the wrist and lifts the free nut to target C.

Phases (one per world, in `phase`): APPROACH -> ORBIT -> CLEAR -> OVER -> DESCEND -> CLOSE ->
TURN -> LIFT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from warp_nutbolt.kernels.observations import obs_columns

APPROACH, ORBIT, CLEAR, OVER, DESCEND, CLOSE, TURN, LIFT = range(8)
PHASE_NAMES = ("approach", "orbit", "clear", "over", "descend", "close", "turn", "lift")


@dataclass(frozen=True)
class ExpertPlan:
    """The expert's geometry and pace (SI units, policy steps)."""

    steps_per_turn: float = 40.0
    """Orbit pace: policy steps per turn of the tool centre around the bolt."""
    pad_clearance: float = 0.011
    """Closest distance of the closed finger block to the bolt axis while orbiting [m]: inside
    the hex corners (13.9 mm for 24 mm across flats) so the block catches them, outside the
    fingers' stems' reach of the shank."""
    grasp_turns_left: float = 0.6
    """Stop pushing with this many turns left to the separation point, then grasp and turn."""
    clear_height: float = 0.025
    """Tool centre height above the nut centre while moving over it with open fingers [m]."""
    grip: float = -0.5
    """Gripper action while holding (a finger target 6 mm inside the flats); with A_g = -1 a
    hand-written controller flung the nut off at separation on one of 8 seeds."""
    close_steps: int = 6
    turn_rate: float = 1.0
    """R_z action while turning the grasped nut with the wrist (0 grips and holds)."""
    turn_rise_factor: float = 1.25
    """While turning with the wrist the tool rises this many times the thread's lead per step."""
    release_margin: float = 0.0002
    """The lift starts this far above the separation point [m]."""
    lift_action: float = 0.3
    """Largest position action while lifting the free nut to C (1.5 mm per step): at full speed
    (5 mm per step) the nut jumped in the pads on its way up."""
    position_gain: float = 0.7
    rotation_gain: float = 0.7
    track_tolerance: float = 0.002
    """The orbit advances only while the tool centre is this close to its orbit point [m]."""
    orbit_from_tool: bool = False
    """Aim the approach at the tool's own angle about the bolt and the orbit a fixed lead ahead of
    it, instead of at a remembered angle that advances while the tool keeps up: the expert's
    action is then a function of the observation, which a policy imitating it needs (DAgger,
    learners/imitation/dagger.py; docs/reproduction.md). Off by default: the curriculum's states come from the
    remembered-angle expert, as they did for every run so far."""
    smooth_alignment: bool = False
    """Over the nut and around it, give actions that change continuously with the state: turn the
    pads toward the flats at a rate that falls smoothly to zero halfway between two of them, and
    lower the tool by how well it is aligned (over the axis, facing the flats, the fingers open)
    instead of switching from hovering to descending once it is. An imitating policy fits a
    switch or a jump with the average of both sides, and hovered where the two met (DAgger,
    docs/reproduction.md). Off by default, as `orbit_from_tool`."""
    yaw_tolerance: float = 0.02
    """Pads' angle to the flats that counts as aligned [rad]."""
    open_width: float = 0.016
    """Finger opening that clears the nut's corners on the way down [m]."""
    open_tolerance: float = 0.002
    """With `smooth_alignment`: the opening short of `open_width` that counts as one tolerance of
    misalignment [m]."""
    settle_tolerance: float = 0.001
    """Position error that ends the move phases [m]."""


def _quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v [N, 3] by xyzw quaternions q [N, 4]."""
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * torch.cross(u, v, dim=1)
    return v + w * t + torch.cross(u, t, dim=1)


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


class PushUnscrewExpert:
    """Batched scripted actions for an `UnscrewEnv` (or anything with its observation layout)."""

    def __init__(self, env, plan: ExpertPlan = ExpertPlan()):
        self.plan = plan
        n, dev = env.num_worlds, env.torch_device
        sc, tc = env.sim_cfg, env.task_cfg
        nb = sc.nut_bolt
        self.col = obs_columns(tc.time_input)
        self.position_scale = tc.controller.position_scale
        self.rotation_scale = tc.controller.rotation_scale
        self.pad_half = (sc.gripper.pad_half_extents[0], 2.0 * sc.gripper.pad_half_extents[1])
        """The closed fingers' block: half width across the pads, and one pad thickness either side."""
        self.lead_per_turn = nb.pitch
        self.separation_height = nb.separation_height
        self.target_height = nb.separation_height + tc.reward.separation_band
        self.phase = torch.zeros(n, dtype=torch.long, device=dev)
        self.orbit_angle = torch.zeros(n, device=dev)
        self.counter = torch.zeros(n, dtype=torch.long, device=dev)
        self.hold_yaw = torch.zeros(n, device=dev)
        self._fresh = torch.ones(n, dtype=torch.bool, device=dev)
        """Worlds whose orbit start and held yaw are taken from the next observation."""
        # Turning the nut off (R_z > 0) runs joint 6 down toward its lower limit.
        self.wrist_stop = sc.robot.joint_lower[5] + tc.reward.wrist_flip_margin

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Start over in the worlds of `mask` (all by default), as after `env.reset`."""
        m = torch.ones_like(self.phase, dtype=torch.bool) if mask is None else mask.to(torch.bool)
        self.phase[m] = APPROACH
        self.counter[m] = 0
        self._fresh |= m

    # --- observation fields -------------------------------------------------------------------

    def _field(self, obs: torch.Tensor, name: str) -> torch.Tensor:
        a, b = self.col[name]
        return obs[:, a:b]

    @staticmethod
    def _yaw_of_quat(q: torch.Tensor) -> torch.Tensor:
        """Twist about +z of xyzw quaternions [rad]."""
        return 2.0 * torch.atan2(q[:, 2], q[:, 3])

    @staticmethod
    def _tool_yaw(q: torch.Tensor) -> torch.Tensor:
        """Heading of the tool's x axis in the horizontal plane (tool pointing down) [rad]."""
        x = _quat_apply(q, torch.tensor([[1.0, 0.0, 0.0]], device=q.device).expand(q.shape[0], 3))
        return torch.atan2(x[:, 1], x[:, 0])

    def _orbit_point(self, axis: torch.Tensor, angle: torch.Tensor, tool_yaw: torch.Tensor) -> torch.Tensor:
        """Tool centre xy on the orbit at `angle`: the block's nearest face `pad_clearance` from the
        axis, whichever way the (fixed) tool faces."""
        out = torch.stack([torch.cos(angle), torch.sin(angle)], dim=1)
        rel = angle - tool_yaw
        support = self.pad_half[0] * torch.cos(rel).abs() + self.pad_half[1] * torch.sin(rel).abs()
        return axis + (self.plan.pad_clearance + support)[:, None] * out

    # --- the policy ---------------------------------------------------------------------------

    @torch.inference_mode()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        p = self.plan
        nut = self._field(obs, "nut_position")
        nut_yaw = self._yaw_of_quat(self._field(obs, "nut_quaternion"))
        bolt = self._field(obs, "bolt_position")
        tcp = self._field(obs, "tcp_position")
        tcp_q = self._field(obs, "tcp_quaternion")
        opening = self._field(obs, "finger_opening")[:, 0]
        tool_yaw = self._tool_yaw(tcp_q)
        axis = bolt[:, :2]
        height = nut[:, 2] - bolt[:, 2]
        f = self._fresh
        tool_angle = torch.atan2(tcp[:, 1] - axis[:, 1], tcp[:, 0] - axis[:, 0])
        self.orbit_angle = torch.where(f, tool_angle, self.orbit_angle)
        self.hold_yaw = torch.where(f, tool_yaw, self.hold_yaw)
        self._fresh = torch.zeros_like(f)

        ph = self.phase
        target = tcp.clone()
        grip = torch.full_like(opening, -1.0)
        yaw_rate = torch.zeros_like(opening)
        yaw_goal = self.hold_yaw.clone()

        orbit_xy = self._orbit_point(axis, tool_angle if p.orbit_from_tool else self.orbit_angle, self.hold_yaw)
        # APPROACH: over the orbit's first point (or the tool's own angle) at the current height, then down to the nut.
        m = ph == APPROACH
        target[m, :2] = orbit_xy[m]
        xy_err = (tcp[:, :2] - orbit_xy).norm(dim=1)
        down = m & (xy_err < p.settle_tolerance)
        target[down, 2] = nut[down, 2]
        arrived = down & ((tcp[:, 2] - nut[:, 2]).abs() < p.settle_tolerance)

        # ORBIT: the closed block pushes the corners round. The remembered point waits for a
        # lagging tool; with orbit_from_tool the point is a fixed lead ahead of the tool, which
        # moving `position_gain` of the way there each step goes round at `steps_per_turn`.
        m = ph == ORBIT
        advance = m & (xy_err < p.track_tolerance)
        self.orbit_angle = torch.where(advance, self.orbit_angle + 2.0 * math.pi / p.steps_per_turn, self.orbit_angle)
        if p.orbit_from_tool:
            orbit_xy = self._orbit_point(axis, tool_angle + 2.0 * math.pi / p.steps_per_turn / p.position_gain, self.hold_yaw)
        else:
            orbit_xy = self._orbit_point(axis, self.orbit_angle, self.hold_yaw)
        target[m, :2] = orbit_xy[m]
        target[m, 2] = nut[m, 2]
        grasp_height = self.separation_height - p.grasp_turns_left * self.lead_per_turn
        pushed = m & (height >= grasp_height)

        # CLEAR: straight up, still closed, until the block is above the nut.
        m = ph == CLEAR
        target[m, 2] = nut[m, 2] + p.clear_height
        cleared = m & (tcp[:, 2] - nut[:, 2] > p.clear_height - p.settle_tolerance)

        # OVER: open, over the axis, pads turned to face two flats (hex: every 60 deg).
        flats = nut_yaw + 0.5 * math.pi
        over_xy = (tcp[:, :2] - nut[:, :2]).norm(dim=1)
        if p.smooth_alignment:
            # Misalignment in tolerances: <= 1 aligned, hovering from 2 up. sin(6x) / 6 is the
            # offset to the nearest flat near one, and 0, not a jump, halfway between two.
            yaw_offset = _wrap(6.0 * (flats - tool_yaw)) / 6.0
            misaligned = torch.maximum(torch.maximum(over_xy / p.settle_tolerance, yaw_offset.abs() / p.yaw_tolerance), 1.0 + (p.open_width - opening) / p.open_tolerance)
            aligned_yaw = tool_yaw + torch.sin(6.0 * (flats - tool_yaw)) / 6.0
            hover = p.clear_height * (misaligned - 1.0).clamp(0.0, 1.0)
            ready = misaligned <= 1.0
            descend_hover = hover
        else:
            aligned_yaw = tool_yaw + _wrap(6.0 * (flats - tool_yaw)) / 6.0
            hover = torch.full_like(opening, p.clear_height)
            ready = (over_xy < p.settle_tolerance) & ((aligned_yaw - tool_yaw).abs() < p.yaw_tolerance) & (opening > p.open_width)
            descend_hover = torch.zeros_like(opening)
        m = ph == OVER
        target[m, :2] = nut[m, :2]
        target[m, 2] = nut[m, 2] + hover[m]
        grip[m] = 1.0
        yaw_goal[m] = aligned_yaw[m]
        over = m & ready

        # DESCEND around the nut with open fingers (smooth: as low as the alignment allows).
        m = ph == DESCEND
        target[m, :2] = nut[m, :2]
        target[m, 2] = nut[m, 2] + descend_hover[m]
        grip[m] = 1.0
        yaw_goal[m] = aligned_yaw[m]
        descended = m & ((tcp[:, 2] - nut[:, 2]).abs() < p.settle_tolerance)

        # CLOSE on the flats, then TURN the rest with the wrist, following the nut up.
        m = (ph == CLOSE) | (ph == TURN)
        target[m, :2] = nut[m, :2]
        target[m, 2] = nut[m, 2]
        # Rise a little faster than the thread lets the nut, so that the pads never hold it down
        # on the thread and carry it off once it is free.
        t = ph == TURN
        target[t, 2] = tcp[t, 2] + p.turn_rate * p.turn_rise_factor * self.lead_per_turn * self.rotation_scale / (2.0 * math.pi)
        grip[m] = p.grip
        yaw_goal[m] = tool_yaw[m]
        self.counter = torch.where(ph == CLOSE, self.counter + 1, self.counter)
        closed = (ph == CLOSE) & (self.counter >= p.close_steps)
        turning = ph == TURN
        at_limit = self._field(obs, "arm_joints")[:, 5] <= self.wrist_stop
        yaw_rate[turning & ~at_limit] = p.turn_rate
        free = turning & (height >= self.separation_height + p.release_margin)

        # LIFT the free nut to target C and hold it there; a nut left behind is not chased.
        m = ph == LIFT
        goal = torch.cat([axis, (bolt[:, 2] + self.target_height)[:, None]], dim=1)
        target[m] = tcp[m] + (goal[m] - nut[m])
        target[m, 2] = torch.minimum(target[m, 2], nut[m, 2] + p.clear_height)
        grip[m] = p.grip
        yaw_goal[m] = tool_yaw[m]

        for done, nxt in ((arrived, ORBIT), (pushed, CLEAR), (cleared, OVER), (over, DESCEND), (descended, CLOSE), (closed, TURN), (free, LIFT)):
            self.phase = torch.where(done, torch.full_like(ph, nxt), self.phase)
        self.hold_yaw = torch.where(self.phase == DESCEND, aligned_yaw, self.hold_yaw)

        actions = torch.zeros(obs.shape[0], 7, device=obs.device)
        actions[:, :3] = (p.position_gain * (target - tcp) / self.position_scale).clamp(-1.0, 1.0)
        lifting = self.phase == LIFT
        actions[lifting, :3] = actions[lifting, :3].clamp(-p.lift_action, p.lift_action)
        # Tilt: turn the tool's z axis back onto -z; yaw: to its goal, or the commanded rate.
        z_tool = _quat_apply(tcp_q, torch.tensor([[0.0, 0.0, 1.0]], device=obs.device).expand(obs.shape[0], 3))
        down = torch.tensor([[0.0, 0.0, -1.0]], device=obs.device).expand_as(z_tool)
        tilt = torch.cross(z_tool, down, dim=1)
        actions[:, 3:5] = (p.rotation_gain * tilt[:, :2] / self.rotation_scale).clamp(-1.0, 1.0)
        yaw_cmd = (p.rotation_gain * _wrap(yaw_goal - tool_yaw) / self.rotation_scale).clamp(-1.0, 1.0)
        actions[:, 5] = torch.where(turning, yaw_rate, yaw_cmd)
        actions[:, 6] = grip
        return actions
