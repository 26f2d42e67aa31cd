"""Normals of a cloud that has none: k-NN PCA, then an outward orientation.

PCA gives each point the axis of least variance of its k nearest neighbours, with an arbitrary
sign. Orientation, in order of preference:

* towards the sensor viewpoint when it is known (a scan sees only surfaces facing the sensor);
* otherwise *consistent* orientation (Hoppe et al. 1992): a minimum spanning tree of the k-NN
  graph weighted by 1 − |n_i·n_j| propagates one sign from a root along the smoothest paths,
  then each connected part is flipped as a whole if its normals point inward on average,
  judged by the vote Σ (p − c)·n with c the cloud centroid.

Propagation along the tree is a product of signs along each root path; pointer jumping computes
all of them in O(log depth) whole-array steps instead of a per-point walk.
Limitation: a part thinner than the k-NN neighbourhood (a spoon's bowl) looks like one sheet to
PCA, so without a viewpoint both of its faces get the same normal and one of them points inward.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

log = logging.getLogger(__name__)


def estimate_normals(points: np.ndarray, k: int = 20, tree: cKDTree | None = None) -> np.ndarray:
    """Unit normals (n, 3) of the best-fit plane through each point's k nearest neighbours.

    points : (n, 3) float64, m. The sign of each normal is arbitrary (see :func:`orient_consistent`).
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if n < 3:
        return np.tile([0.0, 0.0, 1.0], (n, 1))
    k = min(k, n)
    tree = tree if tree is not None else cKDTree(points)
    _, nb = tree.query(points, k=k)
    local = points[nb] - points[nb].mean(axis=1, keepdims=True)  # (n, k, 3)
    cov = np.einsum("nki,nkj->nij", local, local)
    _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues: column 0 is the least-variance axis
    normals = vecs[:, :, 0]
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def orient_towards(points: np.ndarray, normals: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """Normals flipped so that n·(viewpoint − p) ≥ 0. viewpoint : (3,) m, object frame."""
    sign = np.where(np.einsum("ij,ij->i", np.asarray(viewpoint) - points, normals) < 0, -1.0, 1.0)
    return normals * sign[:, None]


def _signs_to_root(parent: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """Product of ``relative`` signs from each node up to (excluding) its root.

    parent : (n,) int, parent[root] == root ; relative : (n,) ±1, sign of a node w.r.t. its parent
    """
    anc = parent.copy()
    acc = relative.astype(np.int8)
    while True:
        nxt = anc[anc]
        if np.array_equal(nxt, anc):
            return acc
        acc = acc * acc[anc]
        anc = nxt


def orient_consistent(
    points: np.ndarray, normals: np.ndarray, k: int = 20, tree: cKDTree | None = None
) -> np.ndarray:
    """Normals (n, 3) with signs made consistent over the surface and pointing outward.

    points : (n, 3) float64, m ; normals : (n, 3) unit, any signs.
    """
    points = np.asarray(points, dtype=float)
    normals = np.asarray(normals, dtype=float)
    n = len(points)
    if n < 2:
        return normals.copy()
    k = min(k, n - 1)
    tree = tree if tree is not None else cKDTree(points)
    _, nb = tree.query(points, k=k + 1)
    rows = np.repeat(np.arange(n), k)
    cols = nb[:, 1:].ravel()
    # Small positive floor: csgraph treats zero weights as missing edges.
    w = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-6
    graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)
    mst = minimum_spanning_tree(graph)
    mst = mst.maximum(mst.T)
    n_comp, labels = connected_components(mst, directed=False)
    # A virtual node n joined to one node of every component turns the forest into one tree.
    roots = np.unique(labels, return_index=True)[1]
    mst = mst.tocoo()
    tree_graph = coo_matrix(
        (np.concatenate([mst.data, np.ones(n_comp)]),
         (np.concatenate([mst.row, np.full(n_comp, n)]), np.concatenate([mst.col, roots]))),
        shape=(n + 1, n + 1),
    ).tocsr()
    tree_graph = tree_graph.maximum(tree_graph.T)
    _, pred = breadth_first_order(tree_graph, n, directed=False, return_predecessors=True)
    parent = pred[:n].astype(np.int64)
    parent[parent == n] = -1
    is_root = parent < 0
    parent[is_root] = np.flatnonzero(is_root)
    rel = np.where(np.einsum("ij,ij->i", normals, normals[parent]) < 0, -1, 1).astype(np.int8)
    rel[is_root] = 1
    oriented = normals * _signs_to_root(parent, rel)[:, None]
    centroid = points.mean(axis=0)
    vote = np.bincount(labels, weights=np.einsum("ij,ij->i", points - centroid, oriented),
                       minlength=n_comp)
    oriented *= np.where(vote[labels] < 0, -1.0, 1.0)[:, None]
    log.debug("oriented %d normals over %d connected parts", n, n_comp)
    return oriented


def estimate_oriented_normals(
    points: np.ndarray, k: int = 20, viewpoint: np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """PCA normals oriented outward, and how they were oriented.

    Returns normals (n, 3) unit and ``"estimated-viewpoint"`` or ``"estimated-consistent"``.
    """
    tree = cKDTree(points)
    normals = estimate_normals(points, k, tree)
    if viewpoint is not None:
        return orient_towards(points, normals, np.asarray(viewpoint, float)), "estimated-viewpoint"
    return orient_consistent(points, normals, k, tree), "estimated-consistent"
