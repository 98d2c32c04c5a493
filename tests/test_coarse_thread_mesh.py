"""The coarse thread meshes (`corner_helix_band`, `sdf.thread_mesh="coarse"`): closed, on the
thread profile, the fine mesh's surface along every column, about 11x fewer triangles."""

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from warp_nutbolt.assets.corner_helix_band import PROFILE_CORNERS
from warp_nutbolt.assets.nut_bolt_mesh import build_bolt_mesh, build_nut_mesh, cached_mesh
from warp_nutbolt.assets.thread_profile import profile_radius
from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.config.sim import NutBoltSpec, SdfParams, SimConfig

SPEC = NutBoltSpec()
BUILD = {"nut": build_nut_mesh, "bolt": build_bolt_mesh}


def _band(kind: str, spec, detail: str) -> tuple[np.ndarray, float, float, float]:
    """The threaded band's vertices (everything after the two hex rings), its z range and radial offset."""
    mesh = BUILD[kind](spec, detail)
    n = spec.segments_per_turn
    if kind == "nut":
        return mesh.vertices[2 * n :], -0.5 * spec.nut_height, 0.5 * spec.nut_height, spec.radial_clearance
    return mesh.vertices[2 * n : -2], spec.head_height, spec.thread_top, 0.0


def _phase_and_turn(v: np.ndarray, spec) -> tuple[np.ndarray, np.ndarray]:
    turn = np.mod(np.arctan2(v[:, 1], v[:, 0]), 2 * math.pi) / (2 * math.pi)
    sign = 1.0 if spec.right_hand else -1.0
    return v[:, 2] / spec.pitch - sign * turn, turn


@pytest.mark.parametrize("kind", ["nut", "bolt"])
@pytest.mark.parametrize("spec", [SPEC, dataclasses.replace(SPEC, segments_per_turn=12), dataclasses.replace(SPEC, right_hand=False)], ids=["48", "12", "left-hand"])
def test_closed_outward_and_as_large_as_the_fine_mesh(kind, spec):
    coarse = trimesh.Trimesh(*dataclasses.astuple(BUILD[kind](spec, "coarse")), process=False)
    fine = trimesh.Trimesh(*dataclasses.astuple(BUILD[kind](spec, "fine")), process=False)
    assert coarse.is_watertight and coarse.is_winding_consistent
    assert coarse.volume > 0  # outward normals
    # The two surfaces share every column's polyline and differ only between columns, where N
    # is a multiple of 16; at 12 the fine rows miss the profile's corners and cut them.
    tolerance = 2e-4 if spec.segments_per_turn % 16 == 0 else 1e-3
    assert abs(coarse.volume - fine.volume) / fine.volume < tolerance


@pytest.mark.parametrize("kind", ["nut", "bolt"])
def test_every_band_vertex_is_on_the_profile_and_inner_ones_are_its_corners(kind):
    v, z_lo, z_hi, offset = _band(kind, SPEC, "coarse")
    phase, _ = _phase_and_turn(v, SPEC)
    radius = np.hypot(v[:, 0], v[:, 1])
    assert np.allclose(radius, profile_radius(phase, SPEC.major_diameter, SPEC.pitch) + offset, rtol=0, atol=1e-12)
    inner = (v[:, 2] > z_lo + 1e-12) & (v[:, 2] < z_hi - 1e-12)
    to_corner = np.min([np.abs(np.mod(phase[inner] - c + 0.5, 1.0) - 0.5) for c in PROFILE_CORNERS], axis=0)
    assert to_corner.max() < 1e-9
    # Four corners a pitch on each of the N columns, less at most one at each end.
    per_column = 4 * (z_hi - z_lo) / SPEC.pitch
    assert SPEC.segments_per_turn * (per_column - 8) <= inner.sum() <= SPEC.segments_per_turn * (per_column + 1)


@pytest.mark.parametrize("kind", ["nut", "bolt"])
def test_each_column_of_the_fine_mesh_lies_on_the_coarse_one(kind):
    """At a fixed angle the profile's radius is linear in z between corners, so the coarse
    column, interpolated at the fine mesh's rows, gives the fine radii exactly."""
    fine, *_ = _band(kind, SPEC, "fine")
    coarse, *_ = _band(kind, SPEC, "coarse")
    _, fine_turn = _phase_and_turn(fine, SPEC)
    _, coarse_turn = _phase_and_turn(coarse, SPEC)
    n = SPEC.segments_per_turn
    for j in range(0, n, 7):
        f = fine[np.isclose(fine_turn, j / n, atol=1e-9) | np.isclose(fine_turn, j / n + 1, atol=1e-9)]
        c = coarse[np.isclose(coarse_turn, j / n, atol=1e-9) | np.isclose(coarse_turn, j / n + 1, atol=1e-9)]
        c = c[np.argsort(c[:, 2])]
        interpolated = np.interp(f[:, 2], c[:, 2], np.hypot(c[:, 0], c[:, 1]))
        assert np.allclose(interpolated, np.hypot(f[:, 0], f[:, 1]), rtol=0, atol=1e-12)


def test_eleven_times_fewer_triangles_at_48_segments_per_turn():
    # Fine: 2 N^2 per turn of thread. Coarse: 2 N per corner crossing per turn, 4 crossings.
    for kind in ("nut", "bolt"):
        fine, coarse = (len(BUILD[kind](SPEC, d).triangles) for d in ("fine", "coarse"))
        assert fine / coarse > 10


def test_coarse_meshes_are_cached_apart_from_fine_ones(tmp_path):
    fine = cached_mesh("bolt", SPEC, cache_dir=tmp_path)
    coarse = cached_mesh("bolt", SPEC, cache_dir=tmp_path, detail="coarse")
    assert len(list(tmp_path.glob("bolt-*.npz"))) == 2
    assert len(coarse.triangles) < len(fine.triangles)
    assert np.array_equal(cached_mesh("bolt", SPEC, cache_dir=tmp_path, detail="coarse").triangles, coarse.triangles)
    with pytest.raises(ValueError, match="allowed: fine, coarse"):
        cached_mesh("bolt", SPEC, cache_dir=tmp_path, detail="medium")


def test_an_unknown_sdf_thread_mesh_is_refused():
    with pytest.raises(ConfigError, match="sdf.thread_mesh='medium'.*allowed: fine, coarse"):
        SimConfig(sdf=SdfParams(thread_mesh="medium"))
