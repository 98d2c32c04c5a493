"""The coarse level of detail of a threaded surface: vertices only where the thread profile's
corners cross each of the N columns around the axis, plus the two end rings.

The basic profile (`thread_profile.py`) is linear in the axial phase between its four corners,
so at a fixed angle the surface's radius is linear in z from one corner to the next. The fine
mesh (`nut_bolt_mesh.py`, rows P/N apart) therefore carries no more shape per column than these
corner points do; it only splits each flank into more rows. Joining neighbouring columns' corner
points gives the same column polylines with about 2 x 4 x N triangles per turn instead of
2 x N x N (12x fewer at N = 48), and the profile's corners stay exact for any N, not only for
multiples of 16. The narrow phase's work grows with the triangle count (docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np

from .thread_profile import CREST_END, CREST_START, ROOT_END, ROOT_START, profile_radius

PROFILE_CORNERS = (CREST_END, ROOT_START, ROOT_END, CREST_START)
"""Axial phases [pitches] where the profile's radius changes slope."""


def _column_heights(z_lo: float, z_hi: float, turn: float, spec) -> np.ndarray:
    """Heights of one column's vertices: both ends and every corner crossing strictly between.

    A corner c crosses the column at angle theta where z / P - s theta / 2 pi = c + k (s = +1 for
    a right-hand thread), so at z = P (c + k + s turn)."""
    pitch, sign = spec.pitch, 1.0 if spec.right_hand else -1.0
    # A crossing closer to an end than this is that end: it would only add a sliver triangle.
    tol = 1e-6 * pitch
    heights = [z_lo, z_hi]
    for c in PROFILE_CORNERS:
        base = c + sign * turn
        for k in range(math.floor(z_lo / pitch - base) - 1, math.ceil(z_hi / pitch - base) + 2):
            z = pitch * (base + k)
            if z_lo + tol < z < z_hi - tol:
                heights.append(z)
    return np.sort(np.asarray(heights))


def _strip(left: list[int], right: list[int], left_key: np.ndarray, right_key: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles joining two neighbouring columns (vertex indices, ascending), outward facing
    when `right` lies counter-clockwise of `left` about +z. Any merge that walks both columns
    upwards tiles the strip without folds; taking the next vertex of lower thread phase (the
    keys) joins points of one corner helix, so that no diagonal cuts across a crease of the
    profile, at the end planes either."""
    tris, i, j = [], 0, 0
    while i < len(left) - 1 or j < len(right) - 1:
        take_left = j == len(right) - 1 or (i < len(left) - 1 and left_key[i + 1] <= right_key[j + 1])
        if take_left:
            tris.append((left[i], right[j], left[i + 1]))
            i += 1
        else:
            tris.append((left[i], right[j], right[j + 1]))
            j += 1
    return tris


def _end_crossings(z_end: float, ring: list[int], spec, offset: float, first_index: int) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Where the profile's corner helices cross an end plane between columns: one vertex each
    (on the profile, so the end's chord does not cut the corner's crease) and the ring chord it
    splits, as (ring vertex j, ring vertex j + 1, new vertex)."""
    n, sign = spec.segments_per_turn, 1.0 if spec.right_hand else -1.0
    points, splits = [], []
    for c in PROFILE_CORNERS:
        turn = math.fmod(sign * (z_end / spec.pitch - c), 1.0) % 1.0
        column = turn * n
        if abs(column - round(column)) < 1e-6:
            continue  # on a column: that column's end vertex is the corner
        j = int(math.floor(column))
        radius = profile_radius(np.array([c]), spec.major_diameter, spec.pitch)[0] + offset
        theta = 2 * math.pi * turn
        splits.append((ring[j], ring[(j + 1) % n], first_index + len(points)))
        points.append((radius * math.cos(theta), radius * math.sin(theta), z_end))
    return np.asarray(points, dtype=float).reshape(-1, 3), splits


def split_edges(triangles: np.ndarray, splits: list[tuple[int, int, int]]) -> np.ndarray:
    """Each triangle with an edge (p, q) of `splits` (either direction) as two, through the
    edge's new vertex x, winding kept; a mesh stays closed when every triangle on the edge is split."""
    if not splits:
        return triangles
    at = {frozenset((p, q)): x for p, q, x in splits}
    out = []
    for tri in triangles.tolist():
        for e in range(3):
            p, q, r = tri[e], tri[(e + 1) % 3], tri[(e + 2) % 3]
            x = at.get(frozenset((p, q)))
            if x is not None:
                out += [(p, x, r), (x, q, r)]
                break
        else:
            out.append(tuple(tri))
    return np.asarray(out, dtype=triangles.dtype)


def corner_helix_band(z_lo: float, z_hi: float, spec, offset: float) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
    """A threaded band from z_lo to z_hi of radius `profile_radius + offset`, facing away from the axis.

    Returns (vertices, triangles, end splits). The first N vertices are the ring at z_lo and the
    next N the ring at z_hi, counter-clockwise from angle 0 as `nut_bolt_mesh` lays out its rings,
    so that caps join the band as they join the fine one; the corner points follow, then the
    corners' crossings of the two end planes. The end splits, (ring vertex, next ring vertex,
    crossing), name the end chords those crossings divide: `split_edges` must divide them in the
    whole mesh, band and caps alike."""
    n = spec.segments_per_turn
    turns = np.arange(n) / n
    sign = 1.0 if spec.right_hand else -1.0
    columns_z = [_column_heights(z_lo, z_hi, t, spec) for t in turns]
    bottom, top = list(range(n)), list(range(n, 2 * n))
    columns, next_index = [], 2 * n
    for j, z in enumerate(columns_z):
        inner = list(range(next_index, next_index + len(z) - 2))
        next_index += len(inner)
        columns.append([bottom[j], *inner, top[j]])
    points_turn = np.concatenate([turns, turns] + [np.full(len(z) - 2, t) for z, t in zip(columns_z, turns)])
    points_z = np.concatenate([np.full(n, z_lo), np.full(n, z_hi)] + [z[1:-1] for z in columns_z])
    theta = 2 * math.pi * points_turn
    radius = profile_radius(points_z / spec.pitch - sign * points_turn, spec.major_diameter, spec.pitch) + offset
    vertices = [np.stack([radius * np.cos(theta), radius * np.sin(theta), points_z], axis=1)]
    triangles = []
    for j in range(n):
        k = (j + 1) % n
        # The thread phase z / P - s turn along each column, the right one at turn (j + 1) / N
        # (1 for the strip that closes the ring).
        left_key = columns_z[j] / spec.pitch - sign * j / n
        right_key = columns_z[k] / spec.pitch - sign * (j + 1) / n
        triangles += _strip(columns[j], columns[k], left_key, right_key)
    splits = []
    for z_end, ring in ((z_lo, bottom), (z_hi, top)):
        points, end_splits = _end_crossings(z_end, ring, spec, offset, next_index)
        vertices.append(points)
        splits += end_splits
        next_index += len(points)
    return np.concatenate(vertices), np.asarray(triangles, dtype=np.int64), splits
