"""What every thread model provides to the simulator, modelled on Newton's SolverBase: built
once for a simulator, then called at fixed points of its step and of a masked reset.

A model says which shapes the bolt and the nut get (`add_bolt_shapes`, `add_nut_shape`), what
contact capacity they need, what runs after each physics step, and what a masked reset must do
after the episode kernel placed the reset worlds' nuts. Every model keeps the nut's thread angle
and whether it is engaged (what observations, resets and replays read). The thread's geometry
(lead, start, separation and seat heights) is the nut and bolt's, the same for every model:
`spec` holds it for the episode kernels that place a nut on the thread.
"""

from __future__ import annotations

import math

import newton
import numpy as np
import warp as wp

from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.kernels.helix import HelixSpec, place_nut_kernel

GRAVITY = 9.81


def thread_friction_torque(spec, flank_friction: float, axial_load: float) -> float:
    """Torque to raise `axial_load` [N] on a 60-degree thread (the screw-jack law) [N m].

    T = F r2 (mu sec a + tan l) / (1 - mu sec a tan l), with r2 the pitch radius, a = 30 deg the
    flank half-angle and l the lead angle. Unscrewing the nut lifts its own weight.
    """
    from warp_nutbolt.assets.thread_profile import pitch_diameter

    d2 = pitch_diameter(spec.major_diameter, spec.pitch)
    tan_lead = spec.pitch / (math.pi * d2)
    mu_sec = flank_friction / math.cos(math.radians(30.0))
    return axial_load * 0.5 * d2 * (mu_sec + tan_lead) / (1.0 - mu_sec * tan_lead)


def thread_spec(scene) -> HelixSpec:
    """The thread's geometry in the bolt's frame, and the helix model's friction for it."""
    cfg = scene.cfg
    nb, hx = cfg.nut_bolt, cfg.helix
    spec = HelixSpec()
    spec.lead = (nb.pitch if nb.right_hand else -nb.pitch) / (2 * math.pi)
    spec.start_height = nb.start_nut_height
    spec.start_yaw = scene.start_nut_yaw
    spec.separation_height = nb.separation_height
    spec.seat_height = nb.head_height + 0.5 * nb.nut_height
    spec.friction_torque = hx.prevailing_torque + thread_friction_torque(nb, hx.flank_friction, scene.nut.mass * GRAVITY)
    spec.viscous = hx.viscous
    spec.engage_radius = hx.engage_radius
    spec.engage_cos_tilt = math.cos(hx.engage_tilt)
    return spec


class ThreadModel:
    """Base class; `sim` is the Simulator being built (its model, solver and indices exist)."""

    @classmethod
    def contacts_per_world(cls, cfg: SimConfig) -> int:
        """Rigid contacts each world may hold under this model."""
        return cfg.contacts_per_world

    @classmethod
    def triangle_pairs_per_world(cls, cfg: SimConfig) -> int | None:
        """The narrow phase's mesh triangle-pair budget per world (None: no mesh contact)."""
        return None

    @classmethod
    def hydroelastic_config(cls, cfg: SimConfig):
        """Newton's hydroelastic contact settings for the collision pipeline (None: no hydroelastic shapes)."""
        return None

    @staticmethod
    def add_bolt_shapes(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, bolt_xf: wp.transform) -> tuple[int, ...]:
        """Add the bolt's collision shapes to one world's builder; return their indices."""
        raise NotImplementedError

    @staticmethod
    def add_nut_shape(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, nut_body: int) -> int:
        """Add the nut's collision shapes to its body; return the index of the one the fingers
        meet (the pads' grip impedance goes to it, `Simulator._stiffen_grip_contacts`)."""
        raise NotImplementedError

    def __init__(self, sim):
        self.sim = sim
        self.spec = thread_spec(sim.scene)
        with wp.ScopedDevice(sim.device):
            self.engaged = wp.ones(sim.cfg.worlds, dtype=wp.int32)
            """1 while the nut is on the thread, 0 once free, int32 (worlds,)."""
            self.thread_angle = wp.zeros(sim.cfg.worlds, dtype=float)
            """Thread angle theta since the start pose [rad], float32 (worlds,); turns = theta / (2 pi)."""

    def after_physics_step(self, state: newton.State, dt: float) -> None:
        """Runs after each solver step on the state it produced (inside a captured graph)."""

    def after_reset(self, reset: wp.array) -> None:
        """Runs after the episode kernel reset the worlds flagged in `reset` (int32, worlds)."""

    def state_arrays(self) -> dict:
        """The model's device state that a checkpoint saves (names as checkpoints hold them)."""
        return {"engaged": self.engaged, "thread_angle": self.thread_angle}

    def place_nut(self, turns: float) -> None:
        """Put every world's nut on its thread `turns` turns from the start pose (position,
        yaw and thread angle; call newton.eval_fk after)."""
        sim = self.sim
        wp.launch(
            place_nut_kernel,
            dim=sim.cfg.worlds,
            inputs=[self.spec, float(2 * math.pi * turns), sim.indices.nut_coord, sim.indices.bolt_position],
            outputs=[sim.state_0.joint_q, self.thread_angle],
            device=sim.device,
        )

    def turns(self) -> np.ndarray:
        """Turns of the nut along the thread since the start, shape (worlds,) (one copy to host)."""
        return self.thread_angle.numpy().astype(np.float64) / (2 * math.pi)
