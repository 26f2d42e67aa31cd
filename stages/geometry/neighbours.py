"""Fixed-radius neighbourhoods of many query points at once, as CSR arrays.

``cKDTree.query_ball_point`` returns Python lists, which costs more than the geometry itself for
10^5-point clouds. ``sparse_distance_matrix(..., output_type="ndarray")`` gives every
(query, point) pair within the radius as flat arrays in one call; sorting them by query gives a
CSR layout on which per-query statistics are ``np.add.reduceat`` / ``np.bincount`` away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Neighbourhoods:
    """Pairs (query q, point j) with ‖x_j − y_q‖ ≤ radius, grouped by query.

    indptr : (m+1,) int64, CSR row pointers over the m queries
    index  : (P,) int64, point indices, sorted by query then point index
    query  : (P,) int64, the query of each pair (``np.repeat(arange(m), counts)``)
    """

    indptr: np.ndarray
    index: np.ndarray
    query: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        """(m,) int64 number of points within the radius of each query."""
        return np.diff(self.indptr)

    def sum(self, values: np.ndarray) -> np.ndarray:
        """Per-query sums of per-pair ``values (P,)`` or ``(P, k)`` -> ``(m,)`` or ``(m, k)``."""
        return segment_sum(values, self.query, len(self.indptr) - 1)


def radius_neighbourhoods(
    queries: np.ndarray, points: np.ndarray, radius: float, tree: cKDTree | None = None
) -> Neighbourhoods:
    """All points within ``radius`` of each query.

    queries : (m, 3) float64, m ; points : (n, 3) float64, m (same frame)
    tree    : an existing ``cKDTree(points)`` to reuse
    """
    queries = np.asarray(queries, dtype=float)
    m = len(queries)
    if m == 0 or len(points) == 0:
        return Neighbourhoods(np.zeros(m + 1, np.int64), np.zeros(0, np.int64),
                              np.zeros(0, np.int64))
    tree = tree if tree is not None else cKDTree(points)
    pairs = cKDTree(queries).sparse_distance_matrix(tree, radius, output_type="ndarray")
    q = pairs["i"].astype(np.int64)
    j = pairs["j"].astype(np.int64)
    # Sorting by (query, point) makes the layout independent of the tree's traversal order.
    order = np.lexsort((j, q))
    q, j = q[order], j[order]
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(np.bincount(q, minlength=m), out=indptr[1:])
    return Neighbourhoods(indptr, j, q)


def segment_sum(values: np.ndarray, query: np.ndarray, m: int) -> np.ndarray:
    """Per-query sums of per-pair ``values (P,)`` or ``(P, k)`` -> ``(m,)`` or ``(m, k)``."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.bincount(query, weights=values, minlength=m)
    return np.stack([np.bincount(query, weights=values[:, c], minlength=m)
                     for c in range(values.shape[1])], axis=1)
