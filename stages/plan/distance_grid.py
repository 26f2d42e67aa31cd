"""Distance bounds to a point cloud from one voxel grid, and the cloud's spacing.

Final check (c)'s deep test (:meth:`fgs.plan.collision.CloudClearance.deep`) asks, for
thousands of balls in the hand's links, whether any cloud point lies inside. A kd-tree answers
each exactly; :class:`DistanceGrid` answers most of them from a distance transform of the
cloud's occupied voxels and leaves the kd-tree only the queries inside its bounds' band.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree


class DistanceGrid:
    """Bounds on the distance of any query point to a cloud, from one voxel grid.

    The cloud's occupied voxels (edge ``h``) and the exact Euclidean distance transform of
    their centres give, at the voxel of a query point q (centre c), a distance D with
    ``D − h√3/2 − |q − c| ≤ d(q) ≤ D + h√3/2 + |q − c|`` (every cloud point lies within h√3/2
    of its voxel's centre, and the distance moves by at most |q − c| from c to q), a band of at
    most ±h√3. The grid covers the cloud's bounding box grown by ``margin``; a query outside it
    is at least its distance to the cloud's bounding box (> ``margin``) from every point.
    :meth:`fgs.plan.collision.CloudClearance.deep` settles most of its sphere tests on these
    bounds and asks the kd-tree only inside the band: same answer, a fraction of the queries.
    With the cloud's kd-tree, :meth:`refine` narrows the band of a query to ``d(c) ± |q − c|``
    with the exact distance d(c) of its voxel's centre, computed the first time a voxel is asked
    about and kept: a ball test near the surface comes back to the same few thousand voxels (on the
    bunny's fit batch 4 420 voxels for 15 000 tests, of which this settles 77 %).

    cloud  : (n, 3) float64, m, object frame (n ≥ 1)
    margin : m, the largest radius that will be asked about
    voxels : the grid's voxel budget; h is the smallest edge (≥ ``h_min``) whose box volume is
             within it (rounding up per axis adds a few per cent).
             2·10⁵ (h ≈ 4 mm on the bunny) is built in ~20 ms, and the bunny's fit batch ran
             as fast with it as with 2·10⁶ (~270 ms to build, which a short plan call would
             not win back).
    """

    def __init__(self, cloud: np.ndarray, margin: float, voxels: int = 200_000,
                 h_min: float = 0.001, tree: cKDTree | None = None) -> None:
        lo = cloud.min(0) - margin
        span = cloud.max(0) + margin - lo
        h = max(h_min, float(np.cbrt(np.prod(span) / voxels)))
        dims = np.ceil(span / h).astype(int) + 1
        occupied = np.zeros(dims, bool)
        occupied[tuple(np.floor((cloud - lo) / h).astype(int).T)] = True
        self.lo, self.h, self.dims, self.margin = lo, h, dims, float(margin)
        self.box = (cloud.min(0), cloud.max(0))
        self.dist = (distance_transform_edt(~occupied) * h).astype(np.float32)
        self.flat = self.dist.reshape(-1)
        # + 1 µm covers the float32 rounding of the stored distances
        self.half = h * np.sqrt(3.0) / 2 + 1e-6
        self.slack = h * np.sqrt(3.0) + 1e-6  # the widest the half-band gets
        self.tree = tree
        self._centre = None  # the exact centre distances asked so far, NaN: not yet

    def _cells(self, q: np.ndarray):
        """``(flat voxel index (k,), inside the grid (k,) bool, |q − voxel centre| (k,))``."""
        # Coordinate-major (3, k) and written out per axis: numpy's reductions over a trailing
        # axis of 3 cost several times the arithmetic (the same operations in the same order).
        u = np.divide(np.subtract(q.T, self.lo[:, None], order="C"), self.h)
        cell = np.floor(u)
        e = u - cell
        e -= 0.5
        e *= e
        off = self.h * np.sqrt(e[0] + e[1] + e[2])
        idx = cell.astype(np.int64)
        dims = self.dims
        inside = (idx[0] >= 0) & (idx[0] < dims[0]) & (idx[1] >= 0) & (idx[1] < dims[1]) & \
            (idx[2] >= 0) & (idx[2] < dims[2])
        flat = (idx[0] * dims[1] + idx[1]) * dims[2] + idx[2]
        return np.where(inside, flat, 0), inside, off

    def refine(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` (k,) m: the distance bounds ``d(c) ∓ |q − c|`` (± 1 nm for the
        rounding) from the exact distance of each query's voxel centre to the cloud, for
        queries ``q (k, 3)``; the triangle inequality makes them hold for any q in the voxel.
        Outside the grid ``(0, inf)``; without a ``tree``, :meth:`bounds`."""
        if self.tree is None:
            return self.bounds(q)
        if self._centre is None:
            self._centre = np.full(self.flat.size, np.nan)
        flat, inside, off = self._cells(q)
        d = np.where(inside, self._centre[flat], np.inf)  # outside: no bound (below)
        new = np.flatnonzero(np.isnan(d))
        if new.size:
            cells, first = np.unique(flat[new], return_inverse=True)
            ijk = np.stack(np.unravel_index(cells, tuple(self.dims)), 1)
            exact = self.tree.query(self.lo + (ijk + 0.5) * self.h, k=1)[0]
            self._centre[cells] = exact
            d[new] = exact[first]
        return np.where(inside, d - off - 1e-9, 0.0), d + off + 1e-9

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` (k,) m: bounds on the distance of ``q (k, 3)`` to the cloud."""
        flat, inside, off = self._cells(q)
        d = np.where(inside, self.flat.take(flat), np.inf)
        half = self.half + off
        lower = d - half
        out = np.flatnonzero(~inside)
        if out.size:
            lo, hi = self.box
            p = q[out]
            lower[out] = np.sqrt((np.maximum(np.maximum(lo - p, p - hi), 0.0) ** 2).sum(1))
        return lower, d + half


def cloud_spacing(cloud: np.ndarray, sample: int = 2000, tree: cKDTree | None = None) -> float:
    """m: the median distance from a cloud point to its nearest neighbour (on an even subsample
    of at most ``sample`` points; 0 for fewer than two points); ``tree``: the cloud's kd-tree,
    when one is at hand."""
    pts = np.asarray(cloud, float).reshape(-1, 3)
    if len(pts) < 2:
        return 0.0
    some = pts[np.linspace(0, len(pts) - 1, min(sample, len(pts))).astype(np.int64)]
    d, _ = (cKDTree(pts) if tree is None else tree).query(some, k=2)
    return float(np.median(d[:, 1]))


__all__ = ["DistanceGrid", "cloud_spacing"]
