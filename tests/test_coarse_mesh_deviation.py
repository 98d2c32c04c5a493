"""How far the coarse thread mesh lies from the thread: against a 96-segment fine mesh (4 um from
a 192-segment one), the coarse bolt is as close as the 48-segment fine bolt, which the chords
between columns bound, at its end planes too, since its diagonals follow the corner helices."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from warp_nutbolt.assets.nut_bolt_mesh import build_bolt_mesh
from warp_nutbolt.config.sim import NutBoltSpec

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


def test_the_coarse_bolt_is_as_close_to_the_thread_as_the_fine_one(reference):
    fine, _ = _deviation(build_bolt_mesh(SPEC), reference)
    coarse, _ = _deviation(build_bolt_mesh(SPEC, "coarse"), reference)
    # The chord between columns bounds both: r (1 - cos(pi / 48)) = 17 um at the 8 mm crest.
    assert 10e-6 < fine.max() < 20e-6
    assert coarse.max() < fine.max() + 1e-6


def test_a_left_hand_coarse_bolt_is_as_close_as_a_right_hand_one():
    left = dataclasses.replace(SPEC, right_hand=False)
    coarse, _ = _deviation(build_bolt_mesh(left, "coarse"), build_bolt_mesh(dataclasses.replace(left, segments_per_turn=96)))
    assert coarse.max() < 20e-6
