import math

import numpy as np
import pytest
import trimesh

from warp_nutbolt.assets.nut_bolt_mesh import build_bolt_mesh, build_nut_mesh, cached_mesh, nut_yaw_on_thread
from warp_nutbolt.assets.thread_profile import basic_minor_diameter, profile_radius
from warp_nutbolt.config.sim import NutBoltSpec

SPEC = NutBoltSpec()


def _tm(mesh):
    return trimesh.Trimesh(mesh.vertices, mesh.triangles, process=False)


@pytest.fixture(scope="module")
def nut():
    return build_nut_mesh(SPEC)


@pytest.fixture(scope="module")
def bolt():
    return build_bolt_mesh(SPEC)


@pytest.mark.parametrize("which", ["nut", "bolt"])
def test_watertight_and_outward(which, nut, bolt):
    tm = _tm(nut if which == "nut" else bolt)
    assert tm.is_watertight
    assert tm.is_winding_consistent
    assert tm.volume > 0  # outward normals


def test_nut_dimensions(nut):
    v = nut.vertices
    assert np.isclose(v[:, 0].max() - v[:, 0].min(), 0.024)  # across flats
    assert np.isclose(v[:, 1].max() - v[:, 1].min(), 0.024 / math.cos(math.pi / 6))  # across corners
    assert np.isclose(v[:, 2].max() - v[:, 2].min(), 0.013)
    bore = np.hypot(v[:, 0], v[:, 1])
    bore = bore[bore < 0.0085]
    assert np.isclose(bore.min(), basic_minor_diameter(0.016, 0.002) / 2 + SPEC.radial_clearance)
    assert np.isclose(bore.max(), 0.008 + SPEC.radial_clearance)


def test_nut_volume_matches_closed_form(nut):
    # Hexagon area minus the bore, whose mean r^2 over one pitch follows from the profile.
    hexagon = math.sqrt(3) / 2 * 0.024**2
    r = profile_radius(np.linspace(0, 1, 200001), 0.016, 0.002) + SPEC.radial_clearance
    expected = 0.013 * (hexagon - math.pi * np.mean(r**2))
    assert abs(_tm(nut).volume - expected) / expected < 2e-3


def test_bolt_dimensions(bolt):
    v = bolt.vertices
    assert np.isclose(v[:, 2].min(), 0.0) and np.isclose(v[:, 2].max(), SPEC.thread_top)
    shank = v[v[:, 2] > SPEC.head_height + 1e-9]
    r = np.hypot(shank[:, 0], shank[:, 1])
    r = r[r > 0]
    assert np.isclose(r.max(), 0.008)
    assert np.isclose(r.min(), basic_minor_diameter(0.016, 0.002) / 2)


def test_threads_mesh_at_the_start_pose(bolt):
    # With the nut at the start height and its yaw from nut_yaw_on_thread, its bore runs parallel
    # to the bolt's thread: bore radius minus bolt radius is the clearance everywhere.
    z = SPEC.start_nut_height
    yaw = nut_yaw_on_thread(z, SPEC.pitch)
    theta = np.linspace(0, 2 * np.pi, 97)
    zz = z + np.linspace(-0.005, 0.005, 41)
    T, Z = np.meshgrid(theta, zz)
    bolt_r = profile_radius(Z / SPEC.pitch - T / (2 * np.pi), 0.016, 0.002)
    local_t, local_z = T - yaw, Z - z
    nut_r = profile_radius(local_z / SPEC.pitch - local_t / (2 * np.pi), 0.016, 0.002) + SPEC.radial_clearance
    assert np.allclose(nut_r - bolt_r, SPEC.radial_clearance, atol=1e-12)


def test_generation_is_deterministic_and_cached(tmp_path):
    a = cached_mesh("nut", SPEC, cache_dir=tmp_path)
    files = list(tmp_path.glob("nut-*.npz"))
    assert len(files) == 1
    b = cached_mesh("nut", SPEC, cache_dir=tmp_path)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)
    assert np.array_equal(build_nut_mesh(SPEC).vertices, a.vertices)
    files[0].write_bytes(b"damaged")  # a damaged cache entry is rebuilt, not trusted
    c = cached_mesh("nut", SPEC, cache_dir=tmp_path)
    assert np.array_equal(c.vertices, a.vertices)


def test_unknown_mesh_kind_is_refused(tmp_path):
    with pytest.raises(ValueError, match="allowed: nut, bolt"):
        cached_mesh("washer", SPEC, cache_dir=tmp_path)
