"""Scripted unscrewing: grasp, turn with the wrist, release, turn the wrist back, re-grasp.

The wrist has finite rotation, so the nut comes off in half turns: each cycle closes the fingers
on two flats, turns joint 6 by `turn_per_grasp` while the arm rises one lead, opens, and winds the
wrist back. Joint-space waypoints come from Newton's IK once, at the start; the nut moves only
through finger contact. Turns and rise are measured from the nut's own pose in the bolt frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from warp_nutbolt.evaluation.turn_counter import TurnCounter
from warp_nutbolt.sim.arm_ik import ArmIK, tool_down_quat
from warp_nutbolt.sim.scene import grasp_yaw
from warp_nutbolt.sim.simulator import Simulator


@dataclass(frozen=True)
class DemoPlan:
    """Timing of the scripted cycle [s] and its size."""

    grasps: int = 3
    turn_per_grasp: float = math.pi
    """Nut rotation per grasp [rad]; a multiple of 60 deg lands the pads on flats again."""
    approach: float = 1.0
    close: float = 0.6
    turn: float = 2.4
    """Wrist turn and wind-back times [s]: half a turn along a minimum-jerk profile in 2.4 s peaks
    at 2.45 rad/s, under the UR5e's 180 deg/s, so the recorded demo can be played on hardware."""
    release: float = 0.4
    wind_back: float = 2.4
    retreat: float = 0.6
    closed_target: float = 0.0
    """Finger target while grasping [m]: inside the nut, so the drive squeezes."""
    open_target: float = 0.02


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10 t^3 - 15 t^4 + 6 t^5 on [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10 - 15 * t + 6 * t**2)


class ScriptedUnscrew:
    """Joint and finger targets per policy step for every world, from a fixed plan."""

    def __init__(self, sim: Simulator, plan: DemoPlan = DemoPlan()):
        self.sim, self.plan = sim, plan
        cfg = sim.cfg
        spec = cfg.nut_bolt
        self.lead = spec.pitch / (2 * math.pi) * (1 if spec.right_hand else -1)
        yaw = grasp_yaw(sim.scene.start_nut_yaw)
        bolt = np.asarray(cfg.scene.bolt_position)
        heights = spec.start_nut_height + self.lead * plan.turn_per_grasp * np.arange(plan.grasps + 1)
        points = [bolt + [0, 0, spec.start_nut_height + cfg.scene.start_tcp_clearance]]
        points += [bolt + [0, 0, h] for h in heights]
        points.append(points[-1] + [0, 0, cfg.scene.start_tcp_clearance])
        ik = ArmIK(cfg, len(points))
        quats = np.repeat(tool_down_quat(yaw)[None], len(points), axis=0)
        q_start = sim.model.joint_q.numpy()[sim.arm_coords()[0]]
        q = ik.solve(np.array(points), quats, np.repeat(q_start[None], len(points), axis=0))
        # The wrist angle is scripted; IK only places the tool centre point (which is on joint 6's axis).
        q[:, 5] = q_start[5]
        self.above, self.grasp, self.lifted = q[0], q[1:-1], q[-1]
        # Tool z points down, so a nut turn of +a about the bolt's +z is a joint-6 turn of -a.
        self.wrist_turn = -plan.turn_per_grasp
        self.frames = self._timeline()

    def _segment(self, q0, q1, f0, f1, seconds):
        n = max(1, int(round(seconds / self.sim.cfg.policy_dt)))
        s = min_jerk((np.arange(n) + 1) / n)[:, None]
        return [(q0 + (q1 - q0) * si, f0 + (f1 - f0) * si[0]) for si in s]

    def _timeline(self) -> list[tuple[np.ndarray, float]]:
        p, o, c = self.plan, self.plan.open_target, self.plan.closed_target
        frames = self._segment(self.above, self.grasp[0], o, o, p.approach)
        for k in range(p.grasps):
            grip, risen = self.grasp[k], self.grasp[k + 1].copy()
            turned = risen.copy()
            turned[5] = grip[5] + self.wrist_turn
            frames += self._segment(grip, grip, o, c, p.close)
            frames += self._segment(grip, turned, c, c, p.turn)
            frames += self._segment(turned, turned, c, o, p.release)
            frames += self._segment(turned, risen, o, o, p.wind_back)
        frames += self._segment(self.grasp[-1], self.lifted, o, o, p.retreat)
        return frames

    def run(self, on_frame=None) -> dict:
        """Play the plan in every world; return the measured turns and rise (world means and all).
        `on_frame(q, finger)` is called after each policy step with the step's targets."""
        sim = self.sim
        arm_idx, finger_idx = sim.arm_coords(), sim.finger_coords()
        targets = sim.control.joint_target_q.numpy()
        start = sim.nut_pose()
        counter = TurnCounter(start)
        for q, finger in self.frames:
            targets[arm_idx] = q
            targets[finger_idx] = finger
            sim.control.joint_target_q.assign(targets)
            sim.step()
            counter.update(sim.nut_pose())
            if on_frame is not None:
                on_frame(q, finger)
        sim.check_capacity()
        end = sim.nut_pose()
        turns = counter.turns
        rise = end[:, 2] - start[:, 2]
        return {
            "worlds": sim.cfg.worlds,
            "thread": sim.cfg.thread,
            "device": sim.cfg.device,
            "policy_steps": len(self.frames),
            "sim_seconds": len(self.frames) * sim.cfg.policy_dt,
            "turns": float(turns.mean()),
            "rise_mm": float(1000 * rise.mean()),
            "rise_per_turn_mm": float(1000 * rise.mean() / turns.mean()) if abs(turns.mean()) > 1e-6 else None,
            "turns_per_world": turns.round(4).tolist(),
            "rise_mm_per_world": (1000 * rise).round(4).tolist(),
        }
