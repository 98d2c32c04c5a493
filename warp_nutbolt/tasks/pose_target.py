"""The controller's TCP pose target per world (`controller.hold_pose`), and the commanded pose it is
measured from: Newton's forward kinematics of each arm at its last command (kernels/controller.py
says why the target exists)."""

from __future__ import annotations

import newton
import warp as wp

from warp_nutbolt.kernels.controller import command_pose_kernel, forget_pose_target_kernel


class PoseTarget:
    """`command` (worlds, 7) and `arm_coords` (worlds, 6): the env's arrays, read when asked."""

    def __init__(self, sim, command: wp.array, arm_coords: wp.array):
        self.sim, self.command, self.arm_coords = sim, command, arm_coords
        worlds = command.shape[0]
        self.position = wp.zeros(worlds, dtype=wp.vec3)
        self.rotation = wp.zeros(worlds, dtype=wp.quat)
        self.taken = wp.zeros(worlds, dtype=wp.int32)
        """0 in a world until the controller takes its target from the commanded pose (after each reset)."""
        self._joint_q = wp.clone(sim.model.joint_q)
        self._state = sim.model.state()

    def commanded_body_q(self) -> wp.array:
        """Body poses with each arm at its last command (the rest as measured)."""
        state = self.sim.state_0
        wp.copy(self._joint_q, state.joint_q)
        wp.launch(command_pose_kernel, dim=self.command.shape[0], inputs=[state.joint_q, self.command, self.arm_coords], outputs=[self._joint_q])
        newton.eval_fk(self.sim.model, self._joint_q, state.joint_qd, self._state)
        return self._state.body_q

    def forget(self, done: wp.array) -> None:
        """Worlds flagged in `done` take a new target from their next commanded pose."""
        wp.launch(forget_pose_target_kernel, dim=done.shape[0], inputs=[done], outputs=[self.taken])

    def arrays(self) -> dict:
        """What a checkpoint saves of it."""
        return {"target_position": self.position, "target_rotation": self.rotation, "target_set": self.taken}
