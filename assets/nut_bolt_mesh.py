"""Procedural, watertight triangle meshes of an ISO metric hex nut and hex bolt.

Both threads follow the basic profile of `thread_profile.py` on a helical grid: vertex rows are
P/N apart in z and N vertices around the axis, so every profile corner lands on a vertex. The
bolt's frame has its origin at the centre of the head's underside with the axis along +z; the
nut's frame is at the nut's centre. A right-hand nut whose centre sits at height z_c on the bolt
has yaw 2 pi z_c / P (mod 2 pi) when its thread meets the bolt's: see `nut_yaw_on_thread`.

Meshes are deterministic and cached as .npz under ~/.cache/warp_nutbolt/meshes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .corner_helix_band import corner_helix_band, split_edges
from .thread_profile import profile_radius

GENERATOR_VERSION = 2
"""Part of every cache key: raised whenever a mesh the generator builds changes (2: the coarse detail)."""
MESH_DETAILS = ("fine", "coarse")
"""Levels of detail of the threaded surfaces: "fine", rows P/N apart (the viewer's and the USD
export's mesh); "coarse", only the profile's corner points on each column (`corner_helix_band`),
the same column polylines with about 12x fewer triangles at N = 48, for the sdf contact."""
CACHE_DIR = Path.home() / ".cache" / "warp_nutbolt" / "meshes"


@dataclass(frozen=True)
class TriangleMesh:
    """Vertices [m], shape (V, 3), float64; triangles, shape (T, 3), int32, counter-clockwise outward."""

    vertices: np.ndarray
    triangles: np.ndarray


def hex_radius(theta: np.ndarray, across_flats: float) -> np.ndarray:
    """Distance from the axis to a hexagon's boundary at angle theta [m]; flats face 0, 60, ... deg."""
    sector = np.mod(theta + math.pi / 6, math.pi / 3) - math.pi / 6
    return 0.5 * across_flats / np.cos(sector)


def thread_phase(theta: np.ndarray, z: np.ndarray, pitch: float, right_hand: bool) -> np.ndarray:
    """Axial phase (pitches) of the thread at (theta, z); a crest lies on phase 0."""
    turn = theta / (2 * math.pi)
    return z / pitch - turn if right_hand else z / pitch + turn


def nut_yaw_on_thread(nut_centre_height: float, pitch: float, right_hand: bool = True) -> float:
    """Yaw [rad] at which the nut mesh, centred at this height on the bolt, meshes with its thread."""
    yaw = 2 * math.pi * math.fmod(nut_centre_height / pitch, 1.0)
    return yaw if right_hand else -yaw


def _ring(radius: np.ndarray, theta: np.ndarray, z: float) -> np.ndarray:
    return np.stack([radius * np.cos(theta), radius * np.sin(theta), np.full_like(theta, z)], axis=1)


def _quads(a0: int, b0: int, n: int) -> np.ndarray:
    """Triangles joining ring a (start index a0) to ring b (start b0), both n long, wrapping.

    Counter-clockwise as seen from outside when ring b lies above ring a and both run
    counter-clockwise about +z with the surface facing outward.
    """
    j = np.arange(n)
    k = (j + 1) % n
    t1 = np.stack([a0 + j, a0 + k, b0 + k], axis=1)
    t2 = np.stack([a0 + j, b0 + k, b0 + j], axis=1)
    return np.concatenate([t1, t2])


def _fan(centre: int, r0: int, n: int) -> np.ndarray:
    """Cap triangles from a centre vertex to a ring, facing +z."""
    j = np.arange(n)
    return np.stack([np.full(n, centre), r0 + j, r0 + (j + 1) % n], axis=1)


def _threaded_rows(z_values, theta, spec, offset: float) -> np.ndarray:
    rows = []
    for z in z_values:
        phase = thread_phase(theta, np.full_like(theta, z), spec.pitch, spec.right_hand)
        rows.append(_ring(profile_radius(phase, spec.major_diameter, spec.pitch) + offset, theta, z))
    return np.concatenate(rows)


def _rows_along(length: float, spec) -> int:
    return max(2, int(round(length / (spec.pitch / spec.segments_per_turn))))


def _threaded_band(z_lo: float, z_hi: float, spec, offset: float, detail: str) -> tuple[np.ndarray, np.ndarray, int, int, list]:
    """A threaded band facing away from the axis: (vertices, triangles, start of the ring at z_lo,
    start of the ring at z_hi, end splits), each ring N vertices counter-clockwise from angle 0;
    the end splits (`corner_helix_band`) are the ring chords to divide in the caps too."""
    n = spec.segments_per_turn
    if detail == "coarse":
        vertices, triangles, splits = corner_helix_band(z_lo, z_hi, spec, offset)
        return vertices, triangles, 0, n, splits
    if detail != "fine":
        raise ValueError(f"mesh detail {detail!r} unknown; allowed: {', '.join(MESH_DETAILS)}")
    theta = 2 * math.pi * np.arange(n) / n
    rows = _rows_along(z_hi - z_lo, spec)
    z_values = z_lo + (z_hi - z_lo) * np.arange(rows + 1) / rows
    triangles = np.concatenate([_quads(i * n, (i + 1) * n, n) for i in range(rows)])
    return _threaded_rows(z_values, theta, spec, offset), triangles, 0, rows * n, []


def build_bolt_mesh(spec, detail: str = "fine") -> TriangleMesh:
    """Hex-head bolt, base at z = 0, threaded shank from the head's top to `spec.thread_top`."""
    n = spec.segments_per_turn
    theta = 2 * math.pi * np.arange(n) / n
    band, band_tris, band_bottom, band_top, splits = _threaded_band(spec.head_height, spec.thread_top, spec, 0.0, detail)
    head = hex_radius(theta, spec.head_across_flats)
    vertices = np.concatenate(
        [
            _ring(head, theta, 0.0),  # head underside rim
            _ring(head, theta, spec.head_height),  # head top rim
            band,
            [[0.0, 0.0, 0.0], [0.0, 0.0, spec.thread_top]],
        ]
    )
    bottom_centre, top_centre = len(vertices) - 2, len(vertices) - 1
    thread0 = 2 * n
    faces = [
        _fan(bottom_centre, 0, n)[:, [0, 2, 1]],  # underside faces -z
        _quads(0, n, n),  # head flats
        _quads(thread0 + band_bottom, n, n)[:, [0, 2, 1]],  # head top annulus, facing +z (inner ring "below")
        thread0 + band_tris,
        _fan(top_centre, thread0 + band_top, n),
    ]
    faces = split_edges(np.concatenate(faces), [(thread0 + p, thread0 + q, thread0 + x) for p, q, x in splits])
    return TriangleMesh(vertices, faces.astype(np.int32))


def build_nut_mesh(spec, detail: str = "fine") -> TriangleMesh:
    """Hex nut centred at the origin, threaded bore meshing with `build_bolt_mesh` at yaw 0, z 0 (mod P)."""
    n = spec.segments_per_turn
    theta = 2 * math.pi * np.arange(n) / n
    h = spec.nut_height
    band, band_tris, band_bottom, band_top, splits = _threaded_band(-0.5 * h, 0.5 * h, spec, spec.radial_clearance, detail)
    outer = hex_radius(theta, spec.nut_across_flats)
    vertices = np.concatenate([_ring(outer, theta, -0.5 * h), _ring(outer, theta, 0.5 * h), band])
    bore0 = 2 * n
    faces = [
        _quads(0, n, n),  # outer flats
        _quads(bore0 + band_top, n, n)[:, [0, 2, 1]],  # top annulus: outer rim above the bore's last row
        _quads(bore0 + band_bottom, 0, n),  # bottom annulus, facing -z
        # The bore faces the axis: reverse the outward winding.
        (bore0 + band_tris)[:, [0, 2, 1]],
    ]
    faces = split_edges(np.concatenate(faces), [(bore0 + p, bore0 + q, bore0 + x) for p, q, x in splits])
    return TriangleMesh(vertices, faces.astype(np.int32))


def build_hex_prism(across_flats: float, height: float, z_bottom: float) -> TriangleMesh:
    """A closed hexagonal prism (6 corners), for convex collision proxies."""
    theta = math.pi / 6 + math.pi / 3 * np.arange(6)
    radius = np.full(6, 0.5 * across_flats / math.cos(math.pi / 6))
    vertices = np.concatenate(
        [_ring(radius, theta, z_bottom), _ring(radius, theta, z_bottom + height), [[0, 0, z_bottom], [0, 0, z_bottom + height]]]
    )
    faces = [_quads(0, 6, 6), _fan(12, 0, 6)[:, [0, 2, 1]], _fan(13, 6, 6)]
    return TriangleMesh(vertices, np.concatenate(faces).astype(np.int32))


def _cache_key(kind: str, spec, detail: str) -> str:
    payload = json.dumps({"kind": kind, "v": GENERATOR_VERSION, "spec": asdict(spec), "detail": detail}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def cached_mesh(kind: str, spec, cache_dir: Path | None = None, detail: str = "fine") -> TriangleMesh:
    """The nut ("nut") or bolt ("bolt") mesh for `spec` at `detail`, generated once and cached atomically."""
    builders = {"nut": build_nut_mesh, "bolt": build_bolt_mesh}
    if kind not in builders:
        raise ValueError(f"mesh kind {kind!r} unknown; allowed: {', '.join(builders)}")
    if detail not in MESH_DETAILS:
        raise ValueError(f"mesh detail {detail!r} unknown; allowed: {', '.join(MESH_DETAILS)}")
    folder = Path(cache_dir) if cache_dir is not None else CACHE_DIR
    path = folder / f"{kind}-{_cache_key(kind, spec, detail)}.npz"
    if path.exists():
        try:
            with np.load(path) as data:
                return TriangleMesh(data["vertices"], data["triangles"])
        except (OSError, KeyError, ValueError):
            path.unlink(missing_ok=True)  # a damaged cache entry is rebuilt
    mesh = builders[kind](spec, detail)
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz.tmp")
    with os.fdopen(fd, "wb") as f:
        np.savez(f, vertices=mesh.vertices, triangles=mesh.triangles)
    os.replace(tmp, path)
    return mesh
