"""The search space of the planner: per hierarchy level, the nodes' contacts, neighbours and
children, with the objective Θ = Q − β R evaluated in batches (docs/CONVENTIONS.md §6).

A grasp C on level l assigns one node of that level to each finger: ``(B, 3)`` int64 node ids, in
finger order F1, F2, F3 (the order the reachability code uses; F3 is the opposing thumb). A node
stands for its representative contact: position (median of its member units) and outward normal.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from fgs.quality.core import ENUMERATE_CONTACTS, GraspQuality, first_closure

#: Θ of an inadmissible grasp (two fingers on one node, or contacts closer than the pads allow).
INVALID = -np.inf


@dataclass(frozen=True)
class LevelSpace:
    """One level: ``positions, normals (m, 3)`` m / unit outward, object frame; CSR neighbours
    (siblings ∪ cousins) and children (into the level below, empty on level 0)."""

    positions: np.ndarray
    normals: np.ndarray
    neighbours_indptr: np.ndarray
    neighbours: np.ndarray
    children_indptr: np.ndarray
    children: np.ndarray
    quality: GraspQuality

    @property
    def size(self) -> int:
        return len(self.positions)

    def neighbour_count(self, nodes: np.ndarray) -> np.ndarray:
        return self.neighbours_indptr[nodes + 1] - self.neighbours_indptr[nodes]

    def child_sets(self, nodes: np.ndarray) -> list[np.ndarray]:
        return [self.children[self.children_indptr[n]:self.children_indptr[n + 1]] for n in nodes]


@dataclass(frozen=True)
class Evaluation:
    """Θ, Q = ε ≥ 0, R (each (B,)) and the nearest reachability sample (B,) of a batch."""

    theta: np.ndarray
    q: np.ndarray
    r: np.ndarray
    sample: np.ndarray


class SearchSpace:
    """The hierarchy prepared for the search, with Θ evaluation.

    hierarchy     : a :class:`fgs.hierarchy.core.Hierarchy` (levels[0] = units, levels[-1] = top)
    reach_index   : anything with ``query(positions (B,3,3), normals (B,3,3) outward)
                    -> (residual (B,), index (B,))`` — :class:`fgs.reach.query.ReachIndex`
    beta          : weight of R in Θ
    mu, k         : friction cone of the quality (``quality`` config)
    min_distance  : m, contacts closer than this are inadmissible (two pads cannot touch there)
    signed        : Θ uses the signed ε (negative outside force closure, see
                    :func:`fgs.quality.core.epsilon_reference`), so the climb has a slope where
                    ε is 0; the recorded Q is always ε ≥ 0
    blocked       : per level, (m_l,) bool nodes no fingertip can get to
                    (:mod:`fgs.plan.access`); a grasp using one is inadmissible (None: none)
    closure_penalty: subtracted from Θ of a grasp without force closure (ε ≤ 0), which can
                    never pass the final check: with 1 every such grasp ranks below every grasp
                    with force closure (Θ of those lies in about [−0.5, 0.3]); 0 = the paper's Θ
    seed_flag     : a callable ``(positions (B,3,3), normals (B,3,3) outward) -> (B,) bool``
                    — :class:`fgs.plan.seed_flag.SeedFlag`: the contact sets whose fit seeds
                    are all deep in the cloud (None: no flag)
    seed_penalty  : ``(level 0, the levels above)``: subtracted from Θ of a flagged grasp with
                    force closure
    """

    def __init__(self, hierarchy, reach_index, *, beta: float, mu: float, k: int,
                 min_distance: float, signed: bool = True,
                 blocked: list[np.ndarray] | None = None, closure_penalty: float = 0.0,
                 seed_flag=None, seed_penalty: tuple[float, float] = (0.0, 0.0)) -> None:
        self.signed = bool(signed)
        self.closure_penalty = float(closure_penalty)
        self.seed_flag = seed_flag
        self.seed_penalty = (float(seed_penalty[0]), float(seed_penalty[1]))
        self.centroid = np.asarray(hierarchy.centroid, dtype=float)
        self.object_radius = float(hierarchy.object_radius)
        self.reach_index = reach_index
        self.beta = float(beta)
        self.min_distance = float(min_distance)
        levels = []
        for lv in hierarchy.levels:
            levels.append(LevelSpace(
                positions=np.asarray(lv.positions, dtype=float),
                normals=np.asarray(lv.normals, dtype=float),
                neighbours_indptr=np.asarray(lv.neighbours_indptr, dtype=np.int64),
                neighbours=np.asarray(lv.neighbours, dtype=np.int64),
                children_indptr=np.asarray(lv.children_indptr, dtype=np.int64),
                children=np.asarray(lv.children, dtype=np.int64),
                quality=GraspQuality(lv.positions, lv.normals, self.centroid,
                                     self.object_radius, mu, k),
            ))
        self.levels: tuple[LevelSpace, ...] = tuple(levels)
        if blocked is not None and [len(b) for b in blocked] != [lv.size for lv in levels]:
            raise ValueError("blocked needs one (m_l,) mask per hierarchy level")
        self.blocked = None if blocked is None else tuple(np.asarray(b, bool) for b in blocked)
        self.evaluations = 0
        # Θ is a pure function of (level, grasp): SHC chains revisit states, and runs and rounds
        # search the same space, so evaluated grasps are remembered (key -> θ, q, r, sample).
        self._cache: list[dict[int, tuple]] = [{} for _ in self.levels]
        self.cache_hits = 0
        self._closure: dict[int, tuple[bool, int]] = {}  # closure_exists per chunk size
        self._residual: list[dict[int, float]] = [{} for _ in self.levels]  # complete_residual

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    def start_level(self) -> int:
        """The highest level with at least three nodes (a random start needs three)."""
        for level in range(self.n_levels - 1, -1, -1):
            if self.levels[level].size >= 3:
                return level
        return 0

    def admissible(self, level: int, grasps: np.ndarray) -> np.ndarray:
        """(B,) bool: three distinct nodes whose contacts are at least ``min_distance`` apart,
        none of them blocked."""
        g = np.asarray(grasps, dtype=np.int64)
        distinct = (g[:, 0] != g[:, 1]) & (g[:, 0] != g[:, 2]) & (g[:, 1] != g[:, 2])
        p = self.levels[level].positions[g]
        d = np.linalg.norm(p[:, [0, 0, 1]] - p[:, [1, 2, 2]], axis=-1)
        ok = distinct & (d.min(axis=1) >= self.min_distance)
        if self.blocked is not None:
            ok &= ~self.blocked[level][g].any(axis=1)
        return ok

    #: Cached evaluations are dropped beyond this many (memory bound).
    CACHE_MAX = 2_000_000

    def _keys(self, level: int, g: np.ndarray) -> np.ndarray:
        """``(B,)`` int64 cache keys of ordered node triples ``g (B, 3)`` on ``level``."""
        n = self.levels[level].size
        return (g[:, 0] * n + g[:, 1]) * n + g[:, 2]

    def evaluate(self, level: int, grasps: np.ndarray) -> Evaluation:
        """Θ = Q − β R of grasps ``(B, 3)`` node ids on ``level``; inadmissible ones get −inf."""
        g = np.asarray(grasps, dtype=np.int64).reshape(-1, 3)
        keys = self._keys(level, g)
        cache = self._cache[level]
        found = [cache.get(key) for key in keys.tolist()]
        miss = np.array([f is None for f in found], dtype=bool)
        out = np.empty((len(g), 4))
        if (~miss).any():
            hit_rows = np.flatnonzero(~miss)
            out[hit_rows] = [found[i] for i in hit_rows]
            self.cache_hits += len(hit_rows)
        if miss.any():
            fresh = self._evaluate(level, g[miss])
            vals = np.stack([fresh.theta, fresh.q, fresh.r, fresh.sample.astype(float)], axis=1)
            out[miss] = vals
            if len(cache) < self.CACHE_MAX:
                cache.update(zip(keys[miss].tolist(), map(tuple, vals.tolist()), strict=True))
        return Evaluation(theta=out[:, 0].copy(), q=out[:, 1].copy(), r=out[:, 2].copy(),
                          sample=out[:, 3].astype(np.int64))

    def complete_residual(self, level: int, grasps: np.ndarray) -> np.ndarray:
        """``(B,)`` the reach index's :meth:`~fgs.reach.query.ReachIndex.complete_residual` of
        admissible grasps ``(B, 3)`` on ``level`` (the caller checks admissibility), remembered
        like Θ: a round's reachable start asks it of up to ``plan.start_samples`` top-level
        triples, and the top level has a few thousand, which the runs and rounds share. No Q is
        computed, so it costs one k-nearest query per new triple."""
        g = np.asarray(grasps, dtype=np.int64).reshape(-1, 3)
        keys = self._keys(level, g).tolist()
        cache = self._residual[level]
        out = np.array([cache.get(k, np.nan) for k in keys], dtype=float)
        miss = np.flatnonzero(np.isnan(out))
        if miss.size:
            lv = self.levels[level]
            fresh = self.reach_index.complete_residual(lv.positions[g[miss]], lv.normals[g[miss]])
            out[miss] = fresh
            if len(cache) < self.CACHE_MAX:
                cache.update(zip([keys[i] for i in miss], fresh.tolist(), strict=True))
        return out

    #: Level-0 spaces up to this many units are searched exhaustively for a force-closure
    #: triple before any round (:meth:`closure_exists`).
    ENUMERATE_UNITS = ENUMERATE_CONTACTS

    def closure_exists(self, chunk: int = 512) -> tuple[bool, int]:
        """``(exists, checked)``: whether some admissible level-0 triple has Q > 0, and how many
        triples were evaluated to decide it. Q is a function of the contact set, so unordered
        triples suffice. Spaces larger than :attr:`ENUMERATE_UNITS` are not enumerated
        (``(True, 0)``: assumed to exist). The triples are taken in strided chunks spread over
        the whole list, and the search stops at the first chunk with force closure, so only a
        space without it pays for every triple. Decided once per space (every plan call on it
        asks)."""
        if chunk not in self._closure:
            self._closure[chunk] = self._closure_search(chunk)
        return self._closure[chunk]

    def _closure_search(self, chunk: int) -> tuple[bool, int]:
        n = self.levels[0].size
        if n > self.ENUMERATE_UNITS:
            return True, 0
        tri = np.array(list(combinations(range(n), 3)), dtype=np.int64).reshape(-1, 3)
        return first_closure(self.levels[0].quality, tri[self.admissible(0, tri)], chunk)

    def _evaluate(self, level: int, g: np.ndarray) -> Evaluation:
        lv = self.levels[level]
        n = len(g)
        q = np.zeros(n)
        r = np.full(n, np.inf)
        sample = np.full(n, -1, dtype=np.int64)
        flagged = np.zeros(n, bool)
        pen = self.seed_penalty[0 if level == 0 else 1]
        flag = self.seed_flag if pen > 0 else None
        ok = self.admissible(level, g)
        if ok.any():
            good = np.flatnonzero(ok)
            q[good] = lv.quality(g[good], signed=self.signed)
            # the flag only where the grasp closes: the others cannot pass anyway
            closing = q[good] > 0 if flag is not None else np.zeros(len(good), bool)
            close = good[closing]
            # A flag on this space's own index answers R there too: its k nearest samples
            # start with R's nearest (one kd-tree query instead of two).
            shared = close.size > 0 and getattr(flag, "index", None) is self.reach_index
            rest = good[~closing] if shared else good
            if rest.size:
                r[rest], sample[rest] = self.reach_index.query(lv.positions[g[rest]],
                                                               lv.normals[g[rest]])
            if close.size:
                p, m = lv.positions[g[close]], lv.normals[g[close]]
                near = None
                if shared:
                    dist, near = self.reach_index.nearest_k(p, m, flag.seeds)
                    r[close], sample[close] = dist[:, 0], near[:, 0]
                flagged[close] = flag(p, m, near=near)
            self.evaluations += len(good)
        theta = np.where(ok, q - self.beta * r - self.closure_penalty * (q <= 0), INVALID)
        theta[flagged] -= pen
        q = np.maximum(q, 0.0)
        return Evaluation(theta=theta, q=q, r=r, sample=sample)


__all__ = ["SearchSpace", "LevelSpace", "Evaluation", "INVALID"]
