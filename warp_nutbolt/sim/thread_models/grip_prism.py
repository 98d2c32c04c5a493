"""The nut as the fingers meet it: a convex hex prism of its outer flats. It is the helix model's
nut shape, and under the sdf model's `grip_shape="prism"` a second shape beside the thread mesh,
so that the fingers hold the same nut on either thread model."""

from __future__ import annotations

import newton

from warp_nutbolt.assets.nut_bolt_mesh import build_hex_prism
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.collision_groups import newton_mesh

PRISM_FRICTION = 0.5
"""Coulomb friction of the prism [-]. MuJoCo takes the larger of a pair's two coefficients, so
against the pads (`gripper.pad_friction`, 1.0) the pads' own governs."""


def add_grip_prism(builder: newton.ModelBuilder, cfg: SimConfig, nut_body: int, collision_group: int, label: str) -> int:
    """Add the prism to the nut's body; return its shape index."""
    # The fingers meet only the outer flats: a convex hex prism is exact there and cheap.
    spec = cfg.nut_bolt
    prism_cfg = newton.ModelBuilder.ShapeConfig(density=0.0, collision_group=collision_group, mu=PRISM_FRICTION)
    prism = newton_mesh(build_hex_prism(spec.nut_across_flats, spec.nut_height, -0.5 * spec.nut_height))
    return builder.add_shape_convex_hull(nut_body, mesh=prism, cfg=prism_cfg, label=label)
