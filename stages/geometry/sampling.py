"""Mesh -> point cloud: uniform area-weighted surface samples thinned to a Poisson-disk set.

The Poisson-disk thinning is a maximal independent set of the "closer than ``min_distance``"
graph, chosen greedily in a random priority order. Luby's rounds compute exactly that greedy set
with whole-array operations: in each round every undecided point whose priority beats all its
undecided neighbours is kept and its neighbours are dropped (O(log n) rounds in practice).

Its density is what the fingertip criteria need: random sequential packing of discs of radius
``min_distance/2`` jams at a covered fraction of ~0.547, i.e. ~0.70 / min_distance² points per
m² on a flat surface at full jamming; drawing only :data:`OVERSAMPLE` uniform samples per kept
point stops short of it, at the :data:`PACKING_DENSITY` we measured.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

#: points per m² ≈ PACKING_DENSITY / min_distance² for our Poisson-disk sets (oversample 5;
#: measured on planes and spheres by tests/test_sampling.py).
PACKING_DENSITY = 0.52
#: uniform samples drawn per kept point before thinning
OVERSAMPLE = 5


def face_normals_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(f, 3)`` (by the winding, right-hand rule) and areas ``(f,)`` m² of faces."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    normals = cross / np.where(norm > 0, norm, 1.0)[:, None]
    return normals, 0.5 * norm


def outward_winding_sign(vertices: np.ndarray, faces: np.ndarray) -> float:
    """+1 if the faces' right-hand normals point outward, −1 if the winding is inverted.

    Uses the signed volume (exact for closed meshes); for open scans whose signed volume is
    near zero, the area-weighted vote of (face centre − centroid)·normal decides.
    """
    tri = vertices[faces]
    normals, areas = face_normals_areas(vertices, faces)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    centre = (tri.mean(1) * areas[:, None]).sum(0) / max(areas.sum(), 1e-300)
    extent = np.ptp(vertices, axis=0).max() if len(vertices) else 0.0
    if abs(volume) > 1e-3 * extent**3:
        return 1.0 if volume > 0 else -1.0
    vote = (np.einsum("ij,ij->i", tri.mean(1) - centre, normals) * areas).sum()
    return 1.0 if vote >= 0 else -1.0


def sample_surface_uniform(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points uniformly distributed over the mesh surface.

    vertices : (v, 3) float64, m, object frame ; faces : (f, 3) int
    Returns points (n, 3) m, the face normals there (n, 3) unit (winding orientation), and the
    face index of each sample (n,).
    """
    normals, areas = face_normals_areas(vertices, faces)
    total = areas.sum()
    if not total > 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64)
    cdf = np.cumsum(areas) / total
    face = np.minimum(np.searchsorted(cdf, rng.random(n), side="right"), len(faces) - 1)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1  # fold the unit square onto the triangle
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    tri = vertices[faces[face]]
    pts = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return pts, normals[face], face.astype(np.int64)


def poisson_disk_indices(
    points: np.ndarray,
    min_distance: float,
    rng: np.random.Generator,
    normals: np.ndarray | None = None,
) -> np.ndarray:
    """Indices (sorted) of a maximal subset of ``points`` no two closer than ``min_distance``.

    Every input point lies within ``min_distance`` of a kept one (maximality), so the subset is
    also a covering at that spacing. With ``normals`` (n, 3), two points whose normals face
    opposite ways (n_a·n_b < −0.5) do not conflict: the two faces of a part thinner than
    ``min_distance`` (a spoon, a wing) are then thinned independently, each at full density.
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(min_distance, output_type="ndarray")
    if normals is not None and len(pairs):
        # −0.5, not 0: faces meeting at a right angle (n_a·n_b = 0 up to rounding) must be
        # treated the same in every frame.
        same_side = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]]) > -0.5
        pairs = pairs[same_side]
    a = np.concatenate([pairs[:, 0], pairs[:, 1]]).astype(np.int64)
    b = np.concatenate([pairs[:, 1], pairs[:, 0]]).astype(np.int64)
    priority = rng.permutation(n)
    state = np.zeros(n, np.int8)  # 0 undecided, 1 kept, -1 dropped
    while True:
        live = (state[a] == 0) & (state[b] == 0)
        a, b = a[live], b[live]
        undecided = state == 0
        if not undecided.any():
            break
        best_nb = np.full(n, -1, np.int64)
        np.maximum.at(best_nb, a, priority[b])
        win = undecided & (priority > best_nb)
        state[win] = 1
        state[b[win[a]]] = -1
    return np.flatnonzero(state == 1)


def min_distance_for(points_per_disc: float, radius: float) -> float:
    """Poisson-disk spacing (m) that puts ~``points_per_disc`` points in a flat disc of ``radius``."""
    return radius * math.sqrt(PACKING_DENSITY * math.pi / points_per_disc)


def sample_surface_poisson(
    vertices: np.ndarray,
    faces: np.ndarray,
    min_distance: float,
    rng: np.random.Generator,
    max_points: int = 2_000_000,
) -> tuple[np.ndarray, np.ndarray]:
    """A Poisson-disk cloud of the mesh surface with outward face normals.

    min_distance : m, spacing of the kept samples (see :func:`min_distance_for`)
    Returns points (n, 3) m and normals (n, 3) unit outward, object frame.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    _, areas = face_normals_areas(vertices, faces)
    expected = PACKING_DENSITY * areas.sum() / min_distance**2
    n_draw = int(min(max_points, max(64, math.ceil(OVERSAMPLE * expected))))
    pts, nrm, _ = sample_surface_uniform(vertices, faces, n_draw, rng)
    keep = poisson_disk_indices(pts, min_distance, rng, normals=nrm)
    return pts[keep], nrm[keep] * outward_winding_sign(vertices, faces)


def sample_surface_count(
    vertices: np.ndarray, faces: np.ndarray, n_points: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A Poisson-disk cloud of about ``n_points`` points (spacing from the surface area)."""
    _, areas = face_normals_areas(np.asarray(vertices, float), np.asarray(faces, np.int64))
    min_distance = math.sqrt(PACKING_DENSITY * areas.sum() / max(n_points, 1))
    return sample_surface_poisson(vertices, faces, min_distance, rng)


def poisson_disk_subsample(
    points: np.ndarray,
    min_distance: float,
    rng: np.random.Generator,
    normals: np.ndarray | None = None,
    target_neighbours: float = 16.0,
    tree: cKDTree | None = None,
) -> np.ndarray:
    """Indices (sorted) of a Poisson-disk subset of a dense cloud at spacing ``min_distance``.

    On a dense cloud (hundreds of points within ``min_distance``) the conflict graph of
    :func:`poisson_disk_indices` would be huge; a random pre-selection thinned to about
    ``target_neighbours`` points per ``min_distance``-ball (estimated on 256 random points)
    gives the same kind of set at a fraction of the cost. Everything depends on point
    indices and distances only, so the subset is invariant under rigid motions of the cloud.
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    tree = tree if tree is not None else cKDTree(points)
    probe = rng.choice(n, size=min(n, 256), replace=False)
    per_ball = float(np.mean(tree.query_ball_point(points[probe], min_distance,
                                                   return_length=True)))
    fraction = min(1.0, target_neighbours / max(per_ball, 1.0))
    rank = rng.permutation(n)
    pool = np.flatnonzero(rank < max(1, math.ceil(fraction * n)))
    keep = poisson_disk_indices(points[pool], min_distance, rng,
                                None if normals is None else normals[pool])
    return pool[keep]
