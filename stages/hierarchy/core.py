"""The fingertip hierarchy (docs/CONVENTIONS.md §3, paper §III-B, Eq. 3–4, Fig. 2).

Units ω = (p, n) are clustered bottom-up with the distance
d(ω_i, ω_j)² = ‖p_i − p_j‖²/L² + α‖n_i − n_j‖² (L = object radius). That distance is the
Euclidean distance of the 6-D embedding x = [p/L, √α n], so Ward (or any scipy linkage) on x
runs once and yields one dendrogram. Level sizes are spaced geometrically from u (level 0, every
unit) to ``top_size``; each level is a cut of that dendrogram, so the partitions are nested.

A cut into k cells keeps the first u − k merges: leaf i's cell is its highest dendrogram
ancestor among the nodes created by those merges. Node ids grow towards the root (merge m
creates node u + m), so "highest ancestor below a threshold" is found for all leaves at once
by pointer jumping on the ancestor array.

Per level above 0, each cell gets a representative: the coordinate-wise median position and the
normalised mean normal of its member units. Neighbours of a node are its siblings (same parent)
and cousins (parents are siblings): together, every other node with the same grandparent; the
top cells are siblings under one virtual root.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.cluster.hierarchy import linkage as scipy_linkage

from fgs.errors import InputError, NoResultError
from fgs.hierarchy.config import HierarchyConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Level:
    """One level of the hierarchy (m cells; object frame, m).

    positions (m, 3), normals (m, 3) unit — representatives (the units themselves on level 0)
    parent (m,) int64 — cell of the next level up containing each cell (−1 on the top level)
    children_indptr (m+1,), children — CSR into the level below (all empty on level 0)
    members_indptr (m+1,), members — CSR of level-0 unit ids in each cell (sorted)
    neighbours_indptr (m+1,), neighbours — CSR into this level: siblings ∪ cousins, no self
    """

    positions: np.ndarray
    normals: np.ndarray
    parent: np.ndarray
    children_indptr: np.ndarray
    children: np.ndarray
    members_indptr: np.ndarray
    members: np.ndarray
    neighbours_indptr: np.ndarray
    neighbours: np.ndarray

    @property
    def size(self) -> int:
        return len(self.positions)

    def children_of(self, i: int) -> np.ndarray:
        return self.children[self.children_indptr[i]:self.children_indptr[i + 1]]

    def members_of(self, i: int) -> np.ndarray:
        return self.members[self.members_indptr[i]:self.members_indptr[i + 1]]

    def neighbours_of(self, i: int) -> np.ndarray:
        return self.neighbours[self.neighbours_indptr[i]:self.neighbours_indptr[i + 1]]


@dataclass(frozen=True)
class Hierarchy:
    """levels[0] = every unit, levels[-1] = the top (≤ top_size cells); linkage (u−1, 4).

    widened : the hierarchy over the units and, after them, the fingertip space's reserve
    (``extract.ridge_reserve``): its unit ids 0..u−1 are this one's; None without a reserve
    """

    levels: tuple[Level, ...]
    centroid: np.ndarray
    object_radius: float
    linkage: np.ndarray
    alpha: float
    method: str
    widened: Hierarchy | None = None

    @property
    def level_sizes(self) -> tuple[int, ...]:
        return tuple(level.size for level in self.levels)

    @property
    def n_units(self) -> int:
        return self.levels[0].size


#: a level keeps at most this share of the cells of the level below (see level_sizes)
MAX_LEVEL_RATIO = 0.75


def level_sizes(n_units: int, levels: int, top_size: int) -> list[int]:
    """Geometrically spaced, strictly decreasing cell counts from ``n_units`` to ``top_size``.

    With ``n_units ≤ top_size`` the hierarchy is level 0 alone. Every level keeps at most
    ``MAX_LEVEL_RATIO`` of the cells below it, so a small hierarchy has fewer levels: a level
    that merges only a few cells leaves most nodes without siblings or cousins, and the search's
    climb there cannot move.
    """
    if n_units <= top_size or levels <= 1:
        return [n_units]
    levels = min(levels, 1 + int(math.log(n_units / top_size) / -math.log(MAX_LEVEL_RATIO)))
    if levels <= 1:
        return [n_units]
    ratio = (top_size / n_units) ** (1.0 / (levels - 1))
    sizes = [n_units]
    for k in range(1, levels):
        size = top_size if k == levels - 1 else int(round(n_units * ratio**k))
        if size < sizes[-1]:
            sizes.append(size)
    return sizes


def embedding(positions: np.ndarray, normals: np.ndarray, object_radius: float,
              alpha: float) -> np.ndarray:
    """(u, 6) points whose Euclidean distance is the unit distance d of docs/CONVENTIONS.md §3."""
    return np.hstack([positions / object_radius, math.sqrt(alpha) * normals])


def unit_distance(p_i, n_i, p_j, n_j, object_radius: float, alpha: float) -> float:
    """Scalar reference of d(ω_i, ω_j)."""
    dp = np.asarray(p_i) - np.asarray(p_j)
    dn = np.asarray(n_i) - np.asarray(n_j)
    return math.sqrt(float(dp @ dp) / object_radius**2 + alpha * float(dn @ dn))


def cut_labels(linkage: np.ndarray, n: int, k: int) -> np.ndarray:
    """Dendrogram node id (n,) int64 of each leaf's cell when the tree is cut into ``k`` cells."""
    parent = np.full(2 * n - 1, -1, np.int64)
    merges = linkage[:, :2].astype(np.int64)
    parent[merges[:, 0]] = np.arange(n, 2 * n - 1)
    parent[merges[:, 1]] = np.arange(n, 2 * n - 1)
    limit = n + (n - k)  # nodes created by the first n − k merges
    up = np.where((parent >= 0) & (parent < limit), parent, np.arange(2 * n - 1))
    while True:
        nxt = up[up]
        if np.array_equal(nxt, up):
            return up[:n]
        up = nxt


def _csr(groups: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR (indptr (m+1,), items) listing the indices i with groups[i] == g, for g < m."""
    order = np.argsort(groups, kind="stable")
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(np.bincount(groups, minlength=m), out=indptr[1:])
    return indptr, order.astype(np.int64)


def _same_group_neighbours(groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR over cells: every other cell with the same group id (siblings ∪ cousins)."""
    m = len(groups)
    _, g = np.unique(groups, return_inverse=True)
    indptr_g, order = _csr(g, int(g.max()) + 1 if m else 0)
    size = np.diff(indptr_g)[g]  # size of each cell's group
    start = indptr_g[g]
    total = int(size.sum())
    owner = np.repeat(np.arange(m), size)
    offset = np.arange(total) - np.repeat(np.cumsum(size) - size, size)
    cand = order[np.repeat(start, size) + offset]
    keep = cand != owner
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(size - 1, out=indptr[1:])
    return indptr, cand[keep]


def _grouped_median(values: np.ndarray, groups: np.ndarray, m: int) -> np.ndarray:
    """Coordinate-wise median (m, d) of ``values (n, d)`` per group (mean of the two middles)."""
    counts = np.bincount(groups, minlength=m)
    start = np.cumsum(counts) - counts
    lo = start + (counts - 1) // 2
    hi = start + counts // 2
    out = np.empty((m, values.shape[1]))
    for c in range(values.shape[1]):
        sorted_vals = values[np.lexsort((values[:, c], groups)), c]
        out[:, c] = 0.5 * (sorted_vals[lo] + sorted_vals[hi])
    return out


def _representatives(positions: np.ndarray, normals: np.ndarray, cell: np.ndarray, m: int,
                     first_member: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median positions (m, 3) and normalised mean normals (m, 3) of each cell's units."""
    med = _grouped_median(positions, cell, m)
    mean = np.stack([np.bincount(cell, weights=normals[:, c], minlength=m) for c in range(3)], 1)
    length = np.linalg.norm(mean, axis=1, keepdims=True)
    # A cell whose normals cancel has no mean direction: keep its first member's normal.
    return med, np.where(length > 1e-12, mean / np.where(length > 0, length, 1.0),
                         normals[first_member])


def build_hierarchy(
    unit_positions: np.ndarray,
    unit_normals: np.ndarray,
    centroid: np.ndarray,
    object_radius: float,
    cfg: HierarchyConfig,
    reserve: tuple[np.ndarray, np.ndarray] | None = None,
) -> Hierarchy:
    """The hierarchy over ``u`` units. unit_positions (u, 3) m, unit_normals (u, 3) unit.

    reserve : ``(positions (v, 3) m, normals (v, 3) unit)``, the space's reserve units: the
    result's ``widened`` is then the hierarchy over the units followed by them (v = 0: None).
    """
    base = _build(unit_positions, unit_normals, centroid, object_radius, cfg)
    if reserve is None or not len(reserve[0]):
        return base
    wide = _build(np.concatenate([base.levels[0].positions, np.asarray(reserve[0], float)]),
                  np.concatenate([base.levels[0].normals, np.asarray(reserve[1], float)]),
                  centroid, object_radius, cfg)
    return dataclasses.replace(base, widened=wide)


def _build(unit_positions, unit_normals, centroid, object_radius, cfg) -> Hierarchy:
    pos = np.asarray(unit_positions, dtype=float)
    nrm = np.asarray(unit_normals, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or nrm.shape != pos.shape:
        raise InputError(f"units have shapes {pos.shape} and {nrm.shape}, expected (u, 3) twice")
    if len(pos) == 0:
        raise NoResultError("no fingertip units to build a hierarchy on (re-run fgs extract)")
    if not (np.isfinite(pos).all() and np.isfinite(nrm).all()) or not object_radius > 0:
        raise InputError("units or object radius are not finite and positive")
    u = len(pos)
    sizes = level_sizes(u, cfg.levels, cfg.top_size)
    if u >= 2:
        link = scipy_linkage(embedding(pos, nrm, object_radius, cfg.alpha), method=cfg.linkage)
    else:
        link = np.zeros((0, 4))
    # cells[k] (u,) = level-k cell of each unit, numbered by first member (deterministic).
    cells = [np.arange(u, dtype=np.int64)]
    for k in sizes[1:]:
        nodes = cut_labels(link, u, k)
        _, first, inverse = np.unique(nodes, return_index=True, return_inverse=True)
        rank = np.argsort(np.argsort(first))  # order cells by their smallest member unit
        cells.append(rank[inverse].astype(np.int64))
    parents = []
    for lo, hi in zip(cells[:-1], cells[1:], strict=True):
        par = np.full(int(lo.max()) + 1, -1, np.int64)
        par[lo] = hi
        # Nesting: every unit of a level-k cell lies in the same level-(k+1) cell.
        if not np.array_equal(par[lo], hi):
            raise AssertionError("dendrogram cuts are not nested")
        parents.append(par)
    parents.append(np.full(sizes[-1], -1, np.int64))
    levels = []
    for k, m in enumerate(sizes):
        mem_ptr, mem = _csr(cells[k], m)
        if k == 0:
            rep_p, rep_n = pos.copy(), nrm.copy()
            ch_ptr, ch = np.zeros(m + 1, np.int64), np.zeros(0, np.int64)
        else:
            rep_p, rep_n = _representatives(pos, nrm, cells[k], m, mem[mem_ptr[:-1]])
            ch_ptr, ch = _csr(parents[k - 1], m)
        # Same grandparent = sibling or cousin; above the top sits one virtual root (-1).
        if k + 1 < len(sizes):
            grand = parents[k + 1][parents[k]]
        else:
            grand = np.full(m, -1, np.int64)
        nb_ptr, nb = _same_group_neighbours(grand)
        levels.append(Level(rep_p, rep_n, parents[k], ch_ptr, ch, mem_ptr, mem, nb_ptr, nb))
    log.info("hierarchy over %d units: level sizes %s", u, sizes)
    return Hierarchy(tuple(levels), np.asarray(centroid, float), float(object_radius), link,
                     float(cfg.alpha), cfg.linkage)
