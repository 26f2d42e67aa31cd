"""``ReachIndex``: the residual R(C) of contact sets against a hand's reachability manifold.

R(C) = the Euclidean distance from the code of C (the set's ``code``: the paper's 6 numbers,
:func:`fgs.reach.code.contact_code`, or the complete 12, :func:`fgs.reach.code.complete_code`)
to the nearest code of the sampled postures (docs/CONVENTIONS.md §4); the nearest posture also gives the
initial joints and pad poses for realization. The kd-tree is rebuilt from the codes whenever a
``ReachSet`` is loaded (a fraction of a second for 10^5 codes) instead of being stored.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fgs.reach.code import code_of, complete_code
from fgs.reach.core import ReachSet

#: samples, nearest by the index's code, among which :meth:`ReachIndex.complete_residual` looks
COMPLETE_POOL = 32


class ReachIndex:
    """Nearest-sample queries on a :class:`ReachSet` (build once, query many batches)."""

    def __init__(self, reach_set: ReachSet, workers: int = 1) -> None:
        if reach_set.n_samples == 0:
            raise ValueError("a ReachIndex needs at least one sample")
        self.reach_set = reach_set
        self.length_scale = float(reach_set.length_scale)
        self.code = getattr(reach_set, "code", "paper")
        self.workers = int(workers)
        self.tree = cKDTree(reach_set.codes, leafsize=16, balanced_tree=False, compact_nodes=True)
        self._complete: np.ndarray | None = None  # (K, 12) the samples' complete codes, on demand

    def __len__(self) -> int:
        return self.reach_set.n_samples

    def codes(self, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """``(B, d)`` codes of contact sets with **outward** object ``normals`` (with this
        manifold's code and length scale)."""
        return code_of(self.code, positions, -np.asarray(normals, dtype=float), self.length_scale)

    def query_codes(self, codes: np.ndarray,
                    upper_bound: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(residual (B,) float64, index (B,) int64)`` of codes ``(B, d)``.

        With ``upper_bound`` the search stops at that residual (much faster for codes far
        from the manifold): such codes get ``residual = upper_bound`` and ``index = -1``.
        """
        c = np.asarray(codes, dtype=float).reshape(-1, self.tree.m)
        if upper_bound is None:
            dist, idx = self.tree.query(c, k=1, workers=self.workers)
            return np.asarray(dist, dtype=float), np.asarray(idx, dtype=np.int64)
        dist, idx = self.tree.query(c, k=1, workers=self.workers,
                                    distance_upper_bound=float(upper_bound))
        far = ~np.isfinite(dist)
        dist = np.where(far, float(upper_bound), dist)
        idx = np.where(far, -1, idx).astype(np.int64)
        return dist, idx

    def query(self, positions: np.ndarray, normals: np.ndarray,
              upper_bound: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Residual R and nearest sample of contact sets.

        positions : (B, 3, 3) float64, m, contact points of F1, F2, F3 (any frame)
        normals   : (B, 3, 3) float64, unit, object normals at the contacts, outward
        returns   : residual (B,) float64 (unitless code distance), index (B,) int64 into the set
        ``upper_bound``: see :meth:`query_codes`.
        """
        return self.query_codes(self.codes(positions, normals), upper_bound)

    def nearest(self, positions: np.ndarray, normals: np.ndarray, k: int) -> np.ndarray:
        """``(B, k)`` int64: the k samples nearest (by code) to each contact set, nearest first
        (``positions``/outward ``normals`` as in :meth:`query`)."""
        return self.nearest_k(positions, normals, k)[1]

    def nearest_k(self, positions: np.ndarray, normals: np.ndarray,
                  k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(distance (B, k) float64, index (B, k) int64)``: the k samples nearest by code,
        nearest first; the first column is :meth:`query`'s residual and sample."""
        k = max(1, min(int(k), len(self)))
        dist, idx = self.tree.query(self.codes(positions, normals), k=k, workers=self.workers)
        return (np.asarray(dist, dtype=float).reshape(-1, k),
                np.asarray(idx, dtype=np.int64).reshape(-1, k))

    def complete_codes(self) -> np.ndarray:
        """``(K, 12)`` the samples' complete codes (:func:`fgs.reach.code.complete_code` of the
        pads, whose normals are the inward ones), computed on the first call."""
        if self._complete is None:
            rs = self.reach_set
            self._complete = complete_code(rs.pad_centres, rs.pad_normals, self.length_scale)
        return self._complete

    def complete_residual(self, positions: np.ndarray, normals: np.ndarray,
                          pool: int = COMPLETE_POOL) -> np.ndarray:
        """``(B,)`` float64: the least complete-code distance from each contact set to the
        ``pool`` samples nearest to it by this index's code (``positions``/outward ``normals``
        as in :meth:`query`).

        The paper's 6 numbers leave out the angles between each normal and the contact
        triangle, so its nearest sample may need quite another posture; among a few dozen
        near ones the complete code finds the sample that fits (docs/plan.md, "Reachable
        starts"). With ``code: complete`` it is R itself. A kd-tree on the 12 numbers would
        answer exactly but costs ~1 ms a query (docs/fit.md); this costs one k-nearest query.
        """
        p = np.asarray(positions, dtype=float).reshape(-1, 3, 3)
        n = np.asarray(normals, dtype=float).reshape(-1, 3, 3)
        if not len(p):
            return np.zeros(0)
        k = max(1, min(int(pool), len(self)))
        _, idx = self.tree.query(self.codes(p, n), k=k, workers=self.workers)
        idx = np.asarray(idx, dtype=np.int64).reshape(len(p), k)
        own = complete_code(p, -n, self.length_scale)
        return np.linalg.norm(self.complete_codes()[idx] - own[:, None], axis=-1).min(1)

    def joints(self, index: np.ndarray) -> np.ndarray:
        """``(B, 8)`` joints (rad) of samples ``index (B,)``."""
        return self.reach_set.joints[np.asarray(index)]

    def pad_poses(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pad_centres (B,3,3) m, pad_normals (B,3,3))`` of samples, palm frame; pad normals
        point out of the pads (the opposite of the object's outward normals at a contact)."""
        idx = np.asarray(index)
        return self.reach_set.pad_centres[idx], self.reach_set.pad_normals[idx]


def complete_residual_reference(index: ReachIndex, positions: np.ndarray, normals: np.ndarray,
                                pool: int = COMPLETE_POOL) -> float:
    """Scalar reference of :meth:`ReachIndex.complete_residual` for ONE contact set ``(3, 3)``
    (outward normals): every sample's code distance, the ``pool`` smallest, and among those the
    least complete-code distance, without the kd-tree (the tests compare them)."""
    from fgs.reach.code import complete_code_reference

    own = index.codes(np.asarray(positions)[None], np.asarray(normals)[None])[0]
    dist = np.sqrt(((index.reach_set.codes - own) ** 2).sum(1))
    near = np.argsort(dist, kind="stable")[:max(1, min(int(pool), len(index)))]
    target = complete_code_reference(positions, -np.asarray(normals, dtype=float),
                                     index.length_scale)
    rs = index.reach_set
    return min(float(np.linalg.norm(complete_code_reference(rs.pad_centres[i], rs.pad_normals[i],
                                                            index.length_scale) - target))
               for i in near)
