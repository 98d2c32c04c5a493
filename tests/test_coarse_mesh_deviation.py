"""How far the coarse thread mesh lies from the thread: against a 96-segment fine mesh (4 um from
a 192-segment one), the coarse bolt's interior is as close as the 48-segment fine bolt's, which
is bound by the chords between columns; only within 0.6 mm of its end planes, where a column's
end joins corners up to 5/16 pitch away, does the coarse mesh deviate more."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from warp_nutbolt.assets.nut_bolt_mesh import build_bolt_mesh
from warp_nutbolt.config import NutBoltSpec

SPEC = NutBoltSpec()


@wp.kernel
def _distance_to_mesh(mesh: wp.uint64, points: wp.array[wp.vec3], out: wp.array[float]):
    i = wp.tid()
    query = wp.mesh_query_point_no_sign(mesh, points[i], 1.0)
    if query.result:
        out[i] = wp.length(wp.mesh_eval_position(mesh, query.face, query.u, query.v) - points[i])


def _deviation(mesh, reference) -> tuple[np.ndarray, np.ndarray]:
    """Distance from `mesh`'s vertices, edge midpoints and centroids to `reference` [m], and their heights."""
    ref = wp.Mesh(points=wp.array(reference.vertices.astype(np.float32), dtype=wp.vec3, device="cpu"), indices=wp.array(reference.triangles.flatten(), dtype=int, device="cpu"))
    tri = mesh.vertices[mesh.triangles]
    points = np.concatenate([mesh.vertices, tri.mean(1), (tri[:, 0] + tri[:, 1]) / 2, (tri[:, 1] + tri[:, 2]) / 2, (tri[:, 0] + tri[:, 2]) / 2])
    out = wp.zeros(len(points), dtype=float, device="cpu")
    wp.launch(_distance_to_mesh, len(points), inputs=[ref.id, wp.array(points.astype(np.float32), dtype=wp.vec3, device="cpu")], outputs=[out], device="cpu")
    return out.numpy(), points[:, 2]


@pytest.fixture(scope="module")
def reference():
    return build_bolt_mesh(dataclasses.replace(SPEC, segments_per_turn=96))


def _interior(z: np.ndarray) -> np.ndarray:
    return (z > SPEC.head_height + 6e-4) & (z < SPEC.thread_top - 6e-4)


def test_the_coarse_bolt_is_as_close_to_the_thread_as_the_fine_one_away_from_its_ends(reference):
    fine, fine_z = _deviation(build_bolt_mesh(SPEC), reference)
    coarse, coarse_z = _deviation(build_bolt_mesh(SPEC, "coarse"), reference)
    # The chord between columns bounds both: r (1 - cos(pi / 48)) = 17 um at the 8 mm crest.
    assert 10e-6 < fine[_interior(fine_z)].max() < 20e-6
    assert coarse[_interior(coarse_z)].max() < fine[_interior(fine_z)].max() + 1e-6
    assert coarse.max() < 65e-6  # the end bands: under the 0.1 mm radial clearance
