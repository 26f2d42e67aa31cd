"""Normals of a scanned cloud: k-NN PCA, oriented towards the camera that saw each point.

A depth camera sees only the outside of a surface, so a normal turned towards the camera is the
outward normal. Each view is estimated on its own points: the viewpoint is then known for every
neighbour, and overlapping noisy views do not blur each other's surfaces.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

_CHUNK = 20_000  # points per batch: bounds the (chunk, k, 3) neighbour array to a few MB


def pca_normals(points: np.ndarray, k: int) -> np.ndarray:
    """Unoriented unit normals (n, 3): the least-variance axis of each point's k-NN (itself incl.).

    points : (n, 3) float64, m. With fewer than 3 points every normal is NaN.
    """
    n = len(points)
    if n < 3:
        return np.full((n, 3), np.nan)
    k = min(k, n)
    _, idx = cKDTree(points).query(points, k=k)
    out = np.empty((n, 3))
    for s in range(0, n, _CHUNK):
        nb = points[idx[s:s + _CHUNK]]  # (c, k, 3)
        nb = nb - nb.mean(axis=1, keepdims=True)
        cov = np.einsum("ckj,ckl->cjl", nb, nb)
        _, vec = np.linalg.eigh(cov)  # ascending eigenvalues
        out[s:s + _CHUNK] = vec[:, :, 0]
    return out


def pca_normal_reference(points: np.ndarray, i: int, k: int) -> np.ndarray:
    """Scalar reference of :func:`pca_normals` for point ``i`` (brute-force k-NN, SVD)."""
    d = np.linalg.norm(points - points[i], axis=1)
    nb = points[np.argsort(d, kind="stable")[: min(k, len(points))]]
    _, _, vt = np.linalg.svd(nb - nb.mean(0))
    return vt[-1]


def orient_towards(normals: np.ndarray, points: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Flip normals (n, 3) so that each points towards ``eye`` (3,) or (n, 3), m."""
    flip = np.einsum("ij,ij->i", normals, np.asarray(eye) - points) < 0
    out = normals.copy()
    out[flip] *= -1
    return out


def view_normals(points: np.ndarray, view: np.ndarray, eyes: np.ndarray, k: int) -> np.ndarray:
    """Outward normals (n, 3) of a multi-view scan, estimated per view.

    points : (n, 3) m; view : (n,) int view id of each point; eyes : (v, 3) camera centres, m.
    """
    out = np.full((len(points), 3), np.nan)
    for v in np.unique(view):
        sel = np.flatnonzero(view == v)
        out[sel] = orient_towards(pca_normals(points[sel], k), points[sel], eyes[v])
    return out
