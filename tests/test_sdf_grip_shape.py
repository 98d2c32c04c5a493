"""`sdf.grip_shape`: on the sdf thread the fingers meet either the threaded mesh or the helix
scene's hex prism, and with the prism the thread mesh meets the bolt alone. The sdf scene
needs CUDA (its SDFs), so this checks the shapes the model adds to a world's builder, with the
thread mesh's SDF left out."""

import newton
import pytest

from warp_nutbolt.config.sim import ConfigError, SdfParams, SimConfig
from warp_nutbolt.sim.collision_groups import GROUP_GRIP_PRISM, GROUP_NUT, GROUP_ROBOT, newton_mesh
from warp_nutbolt.sim.scene import cached_mesh
from warp_nutbolt.sim.thread_models import sdf as sdf_model
from warp_nutbolt.sim.thread_models.helix import HelixThread


def _world_with_two_robot_shapes():
    builder = newton.ModelBuilder()
    robot = newton.ModelBuilder.ShapeConfig(density=0.0, collision_group=GROUP_ROBOT)
    finger = builder.add_body(mass=0.1, label="finger")
    pads = [builder.add_shape_box(finger, hx=0.01, hy=0.01, hz=0.01, cfg=robot) for _ in range(2)]
    nut = builder.add_body(mass=0.03, label="nut")
    return builder, pads, nut


@pytest.fixture
def no_sdf(monkeypatch):
    """The thread mesh without its SDF (which only CUDA builds)."""
    monkeypatch.setattr(sdf_model, "_sdf_mesh", lambda cfg, kind: newton_mesh(cached_mesh(kind, cfg.nut_bolt, detail=cfg.sdf.thread_mesh)))


def _add(grip_shape: str):
    cfg = SimConfig(sdf=SdfParams(grip_shape=grip_shape))
    builder, pads, nut = _world_with_two_robot_shapes()
    meshes = {"nut": cached_mesh("nut", cfg.nut_bolt)}
    grip = sdf_model.SdfThread.add_nut_shape(builder, cfg, meshes, nut)
    return builder, pads, nut, grip


def test_the_mesh_grip_gives_the_fingers_the_thread_mesh(no_sdf):
    builder, pads, nut, grip = _add("mesh")
    assert builder.shape_count == 3 and builder.shape_body[grip] == nut
    assert builder.shape_type[grip] == newton.GeoType.MESH and builder.shape_collision_group[grip] == GROUP_NUT
    assert not builder.shape_collision_filter_pairs


def test_the_prism_grip_gives_the_fingers_the_helix_nut_and_the_thread_the_bolt_alone(no_sdf):
    builder, pads, nut, grip = _add("prism")
    thread = grip - 1
    assert builder.shape_count == 4 and builder.shape_body[grip] == builder.shape_body[thread] == nut
    assert builder.shape_type[thread] == newton.GeoType.MESH and builder.shape_collision_group[thread] == GROUP_NUT
    assert builder.shape_type[grip] == newton.GeoType.CONVEX_MESH and builder.shape_collision_group[grip] == GROUP_GRIP_PRISM
    # The thread mesh never meets a robot shape; the prism does (a positive group meets the negative).
    filtered = {tuple(sorted(p)) for p in builder.shape_collision_filter_pairs}
    assert {tuple(sorted((thread, pad))) for pad in pads} <= filtered
    assert not any(grip in p for p in filtered)
    # The same prism as the helix scene's nut: vertices and friction.
    helix_builder, _, helix_nut = _world_with_two_robot_shapes()
    helix_shape = HelixThread.add_nut_shape(helix_builder, SimConfig(), {}, helix_nut)
    assert builder.shape_material_mu[grip] == helix_builder.shape_material_mu[helix_shape] == 0.5
    ours, theirs = builder.shape_source[grip], helix_builder.shape_source[helix_shape]
    assert (ours.vertices == theirs.vertices).all()


def test_an_unknown_grip_shape_is_refused():
    with pytest.raises(ConfigError, match="sdf.grip_shape='box' is not a grip shape; allowed: mesh, prism"):
        SimConfig(sdf=SdfParams(grip_shape="box"))
