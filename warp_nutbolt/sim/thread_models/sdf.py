"""The sdf thread model: the nut's and the bolt's procedural thread meshes meet through Newton's
SDF mesh contact, and the solver alone turns the nut on the thread (CUDA only). The fingers meet
the thread mesh too, or with `sdf.grip_shape="prism"` the helix scene's prism. Nothing runs
after a step; the thread angle is the one a reset placed the nut at (the nut's pose is the state)."""

from __future__ import annotations

import newton
import warp as wp

from warp_nutbolt.assets.nut_bolt_mesh import cached_mesh
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.sim.collision_groups import GROUP_GRIP_PRISM, GROUP_NUT, GROUP_ROBOT, newton_mesh
from warp_nutbolt.sim.thread_models.base import ThreadModel
from warp_nutbolt.sim.thread_models.grip_prism import add_grip_prism


def _thread_shape_config(cfg: SimConfig) -> newton.ModelBuilder.ShapeConfig:
    sdf = cfg.sdf
    return newton.ModelBuilder.ShapeConfig(
        density=0.0, collision_group=GROUP_NUT, mu=sdf.thread_friction, gap=sdf.contact_gap, mu_torsional=0.0, mu_rolling=0.0,
        # Both thread meshes hydroelastic: Newton meets them through their pressure fields' contact
        # patch; the fingers (not hydroelastic) still meet the nut through point contacts.
        is_hydroelastic=sdf.contact_model == "hydroelastic", kh=sdf.hydroelastic_stiffness,
    )  # fmt: skip


def _sdf_mesh(cfg: SimConfig, kind: str) -> newton.Mesh:
    """The thread's collision mesh at `sdf.thread_mesh` detail, with its SDF; the scene's own
    meshes (the viewer's and the USD export's) stay fine."""
    out = newton_mesh(cached_mesh(kind, cfg.nut_bolt, detail=cfg.sdf.thread_mesh))
    out.build_sdf(max_resolution=cfg.sdf.max_resolution, narrow_band_range=cfg.sdf.narrow_band, margin=cfg.sdf.contact_gap)
    return out


class SdfThread(ThreadModel):
    def __init__(self, sim):
        super().__init__(sim)
        if sim.cfg.sdf.thread_solimp is not None:
            self._stiffen_thread_contacts(sim.cfg.sdf.thread_solimp)

    def _stiffen_thread_contacts(self, solimp) -> None:
        """Give the bolt's geoms `solimp` and priority over the nut's, once, at start-up.

        MuJoCo mixes two geoms' solimp half and half, and the nut's mesh carries the pads' grip
        impedance, so a solimp for the thread alone goes on the bolt with a higher priority (the
        contact then takes the bolt's solimp, friction and condim, which the thread shapes share).
        Newton's builder sets neither per shape; we write MuJoCo-Warp's arrays as for the grip.
        """
        m = self.sim.solver.mjw_model
        bolt = self.sim.geoms_of(self.sim.scene.layout.bolt_shapes, "bolt")
        geom_solimp = m.geom_solimp.numpy()
        geom_solimp[bolt] = solimp
        m.geom_solimp.assign(geom_solimp)
        priority = m.geom_priority.numpy()
        priority[bolt.any(axis=0)] = priority.max() + 1
        m.geom_priority.assign(priority)

    @classmethod
    def contacts_per_world(cls, cfg: SimConfig) -> int:
        return cfg.sdf.contacts_per_world

    @classmethod
    def triangle_pairs_per_world(cls, cfg: SimConfig) -> int | None:
        return cfg.sdf.triangle_pairs_per_world

    @classmethod
    def hydroelastic_config(cls, cfg: SimConfig):
        if cfg.sdf.contact_model != "hydroelastic":
            return None
        k = cfg.sdf.hydroelastic_buffer_multiplier
        return newton.geometry.HydroelasticSDF.Config(buffer_mult_broad=k, buffer_mult_iso=k, buffer_mult_contact=k)

    @staticmethod
    def add_bolt_shapes(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, bolt_xf: wp.transform) -> tuple[int, ...]:
        return (builder.add_shape_mesh(-1, xform=bolt_xf, mesh=_sdf_mesh(cfg, "bolt"), cfg=_thread_shape_config(cfg), label="bolt"),)

    @staticmethod
    def add_nut_shape(builder: newton.ModelBuilder, cfg: SimConfig, meshes: dict, nut_body: int) -> int:
        thread = builder.add_shape_mesh(nut_body, mesh=_sdf_mesh(cfg, "nut"), cfg=_thread_shape_config(cfg), label="nut")
        if cfg.sdf.grip_shape == "mesh":
            return thread
        # "prism": the fingers get the helix scene's nut, and the thread mesh meets the bolt alone.
        grip = add_grip_prism(builder, cfg, nut_body, GROUP_GRIP_PRISM, label="nut_grip")
        for shape, group in enumerate(builder.shape_collision_group):
            if group == GROUP_ROBOT:
                builder.add_shape_collision_filter_pair(thread, shape)
        return grip
