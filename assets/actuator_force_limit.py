"""A joint drive's force limit carried on its MuJoCo actuator, not only on the joint.

Newton gives a revolute or prismatic joint's `effort_limit` to MuJoCo as the joint's
`actfrcrange`, a clamp on the sum of the forces of the actuators on that joint. MuJoCo's
implicit step maps differentiate the actuator's force to build their metric (implicitfast:
M + h D; discrete: M + h D + h^2 K) and drop an actuator whose force sits at its own
`forcerange`, but not one held by the joint's `actfrcrange`. A drive at the joint clamp then
keeps its K (and D) in the metric although its force no longer changes with position or speed;
under "discrete" that caps the joint's speed at effort / (h K), far below the UR5e's rated speed
(docs/grip.md). Authoring the same limit as the drive's actuator `forcerange`, the way an MJCF
`<position forcerange=...>` does, makes MuJoCo treat the clamped drive as the constant force
it is. The joint's own limit stays, for other solvers.
"""

from __future__ import annotations

import newton
import warp as wp
from newton.solvers import SolverMuJoCo

_SET_HERE = ("mujoco:ctrl", "mujoco:ctrl_source", "mujoco:ctrl_type", "mujoco:actuator_trnid", "mujoco:actuator_trntype")


def limit_drive_force_on_its_actuator(builder: newton.ModelBuilder, joint: int) -> None:
    """Give the position drive of single-axis `joint` an actuator force range of +-its effort limit.

    SolverMuJoCo merges a "mujoco:actuator" row that names a joint's DOF with the JOINT_TARGET
    source into the actuator it builds for that DOF's target, so the drive still follows
    `Control.joint_target_q`, with `target_ke` and `target_kd` as set on the joint.
    """
    SolverMuJoCo.register_custom_attributes(builder)
    if builder.joint_type[joint] not in (newton.JointType.REVOLUTE, newton.JointType.PRISMATIC):
        raise ValueError(f"joint {joint} is a {newton.JointType(builder.joint_type[joint]).name} joint; only revolute and prismatic drives have one force limit")
    dof = builder.joint_qd_start[joint]
    limit = float(builder.joint_effort_limit[dof])
    row = {
        attribute.key: attribute.default
        for attribute in builder.custom_attributes.values()
        if attribute.frequency == "mujoco:actuator" and attribute.key not in _SET_HERE
    }
    row.update(
        {
            "mujoco:ctrl_source": int(SolverMuJoCo.CtrlSource.JOINT_TARGET),
            "mujoco:ctrl_type": int(SolverMuJoCo.CtrlType.POSITION),
            "mujoco:actuator_trnid": wp.vec2i(dof, -1),
            "mujoco:actuator_trntype": int(SolverMuJoCo.TrnType.JOINT),
            "mujoco:actuator_world": builder.current_world,
            "mujoco:actuator_forcerange": wp.vec2(-limit, limit),
            "mujoco:actuator_has_forcerange": 1,
            "mujoco:actuator_forcelimited": 1,
        }
    )
    builder.add_custom_values(**row)
