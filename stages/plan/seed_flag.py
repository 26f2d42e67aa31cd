"""The deep-seed flag: a contact set whose every fit seed leaves the hand deep in the cloud.

The final check fits the hand from reach samples aligned onto the contacts (its seeds,
:meth:`fgs.plan.fit_check.FitCheck.fit`). Where each of them, rigidly aligned, already has a
link other than the pads deep in the object, the set almost never passes the check: on plane
r1, 81 % of the failed fits and 84 % of the collisions have such seeds, and 3 % of the passes
(docs/fit.md, "The fit's own seeds"). The search cannot afford the fit, but it can afford this:
:class:`SeedFlag` answers it for the ``seeds`` nearest samples by code in ~55–100 µs per contact
set, and :class:`fgs.plan.space.SearchSpace` takes a penalty off Θ of a flagged set
(``plan.deep_seed_penalty``; docs/plan.md, "Deep seeds in Θ"). The fit spreads its seeds over
the 64 nearest by approach direction; the 16 nearest cost a quarter of the query and led the
search as well (plane r1: 3.30 against 3.42 rounds with the exact test).

*Deep* is decided on the check's own :class:`fgs.plan.distance_grid.DistanceGrid` of the cloud:
a core sphere (:func:`fgs.plan.collision.core_spheres`, at the check's depth for each link) whose
voxel's distance D plus its offset from the voxel's centre is below its radius holds an occupied
voxel's centre. That is the grid's resolution (h ≈ 4–6 mm), not the check's exact test: it is a
prediction for the search, and the check still decides.

Lengths m, object frame.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from fgs.geometry.transforms import fit_rigid
from fgs.hand.model import HandModel
from fgs.plan.collision import core_spheres
from fgs.plan.distance_grid import DistanceGrid

log = logging.getLogger(__name__)

_warm = False


def sphere_sets(hand: HandModel, links, depths) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                           np.ndarray]:
    """The core spheres of ``links`` (indices) at ``depths`` (m, one per link):
    ``(used links (L,), slot into them (P,), centres (P, 3) in the link frame, radii (P,))``,
    the largest first (a deep seed is found sooner)."""
    used = sorted({int(li) for li in links})
    slot_of = {li: i for i, li in enumerate(used)}
    slot, centres, radii = [], [], []
    for li, d in zip(links, depths, strict=True):
        for shape in hand.links[int(li)].shapes:
            c, r = core_spheres(shape, float(d))
            if len(c):
                slot += [slot_of[int(li)]] * len(c)
                centres.append(c @ shape.shape2link[:3, :3].T + shape.shape2link[:3, 3])
                radii += [r] * len(c)
    if not radii:
        return np.array(used, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0)
    radii_a = np.array(radii, float)
    order = np.argsort(-radii_a, kind="stable")
    return (np.array(used, np.int64), np.array(slot, np.int64)[order],
            np.ascontiguousarray(np.concatenate(centres)[order]), radii_a[order])


def deep_spheres(grid: DistanceGrid, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``(...,)`` bool: spheres ``centres (..., 3)`` m of ``radii`` (broadcast) that hold an
    occupied voxel's centre by the grid's bound, D(voxel) + |q − voxel centre| < r; a centre
    outside the grid holds none."""
    q = np.asarray(centres, float)
    u = (q - grid.lo) / grid.h
    cell = np.floor(u)
    inside = np.all((cell >= 0) & (cell < grid.dims), axis=-1)
    idx = np.where(inside[..., None], cell, 0).astype(np.int64)
    dims = grid.dims
    flat = (idx[..., 0] * dims[1] + idx[..., 1]) * dims[2] + idx[..., 2]
    off = grid.h * np.linalg.norm(u - cell - 0.5, axis=-1)
    return inside & (grid.flat[flat] + off < radii)


class SeedFlag:
    """Which contact sets have every fit seed deep in the cloud.

    reach_set : the :class:`fgs.reach.core.ReachSet` the check fits from; index its
                :class:`fgs.reach.query.ReachIndex`
    hand      : the :class:`fgs.hand.model.HandModel`
    links     : (l,) int link indices tested (the check's links other than the pads); depths
                (l,) m, how deep a cloud point must be inside each to count
    grid      : the cloud's :class:`fgs.plan.distance_grid.DistanceGrid`
    seeds     : how many reach samples, nearest by code, must all be deep
    """

    def __init__(self, reach_set, index, hand: HandModel, links, depths, grid: DistanceGrid,
                 seeds: int = 16) -> None:
        self.reach_set, self.index, self.hand, self.grid = reach_set, index, hand, grid
        self.seeds = max(1, min(int(seeds), reach_set.n_samples))
        self.used, self.slot, self.centres, self.radii = sphere_sets(hand, links, depths)
        self._pad_c = np.ascontiguousarray(reach_set.pad_centres, dtype=float)
        self._pad_n = np.ascontiguousarray(reach_set.pad_normals, dtype=float)
        # The links' palm-frame poses of the samples asked about so far (forward kinematics
        # on first use: a plan asks about a fraction of the samples).
        self._row = np.full(reach_set.n_samples, -1, np.int64)
        self._frames = np.zeros((0, len(self.used), 3, 4))
        self._n = 0
        self._dims = np.asarray(grid.dims, np.int64)
        self._lo = np.asarray(grid.lo, dtype=float)
        self.calls, self.asked, self.flagged, self.seconds = 0, 0, 0, 0.0
        warm()

    def _ensure(self, samples: np.ndarray) -> None:
        new = np.unique(samples[self._row[samples] < 0])
        if not new.size:
            return
        frames = self.hand.fk(self.reach_set.joints[new]).link_frames[:, self.used, :3, :]
        need = self._n + len(new)
        if need > len(self._frames):
            grown = np.zeros((max(need, 2 * len(self._frames), 1024),) + self._frames.shape[1:])
            grown[:self._n] = self._frames[:self._n]
            self._frames = grown
        self._frames[self._n:need] = frames
        self._row[new] = np.arange(self._n, need)
        self._n = need

    def __call__(self, positions: np.ndarray, normals_out: np.ndarray,
                 near: np.ndarray | None = None) -> np.ndarray:
        """``(B,)`` bool for contact sets ``positions (B, 3, 3)`` m with outward object
        ``normals_out (B, 3, 3)``: every one of the ``seeds`` nearest samples, rigidly aligned
        onto the contacts, has a core sphere deep in the cloud. ``near (B, seeds)``: those
        samples, when the caller has queried them already (``index.nearest_k``)."""
        t0 = time.perf_counter()
        c = np.ascontiguousarray(positions, dtype=float).reshape(-1, 3, 3)
        m = np.ascontiguousarray(normals_out, dtype=float).reshape(-1, 3, 3)
        out = np.zeros(len(c), np.bool_)
        if len(c) and len(self.radii):
            from fgs.plan.seed_flag_kernel import flag

            if near is None:
                near = self.index.nearest(c, m, self.seeds)
            near = np.ascontiguousarray(near, dtype=np.int64)
            self._ensure(near)
            flag(near, c, m, self._pad_c, self._pad_n, self._frames, self._row, self.slot,
                 self.centres, self.radii, self.grid.flat, self._lo,
                 float(self.grid.h), self._dims, out)
        self.calls += 1
        self.asked += len(c)
        self.flagged += int(out.sum())
        self.seconds += time.perf_counter() - t0
        return out

    def reference(self, positions: np.ndarray, normals_out: np.ndarray) -> np.ndarray:
        """The same flags by whole numpy arrays (``fit_rigid`` and the forward kinematics of
        every seed): the compiled loop's reference."""
        c = np.asarray(positions, dtype=float).reshape(-1, 3, 3)
        m = np.asarray(normals_out, dtype=float).reshape(-1, 3, 3)
        if not len(c) or not len(self.radii):
            return np.zeros(len(c), bool)
        rs = self.reach_set
        near = self.index.nearest(c, m, self.seeds)  # (B, k)
        palm = fit_rigid(rs.pad_centres[near], c[:, None], rs.pad_normals[near], -m[:, None])
        links = self.hand.fk(rs.joints[near.reshape(-1)]).link_frames[:, self.used]
        frames = palm.reshape(-1, 1, 4, 4) @ links  # (B k, L, 4, 4)
        f = frames[:, self.slot]  # (B k, P, 4, 4)
        world = np.einsum("npij,pj->npi", f[..., :3, :3], self.centres) + f[..., :3, 3]
        deep = deep_spheres(self.grid, world, self.radii).any(-1)
        return deep.reshape(near.shape).all(1)


def warm() -> float:
    """Compile the kernel or load it from numba's cache; seconds taken (0 once done)."""
    global _warm
    if _warm:
        return 0.0
    t0 = time.perf_counter()
    from fgs.plan.seed_flag_kernel import flag

    eye = np.zeros((1, 1, 3, 4))
    eye[0, 0, :, :3] = np.eye(3)
    pads = np.array([[[0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]]], float)
    normals = -pads / 0.05
    flag(np.zeros((1, 1), np.int64), pads.copy(), normals.copy(), pads, -normals, eye,
         np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 3)), np.ones(1),
         np.zeros(1, np.float32), np.zeros(3), 1.0, np.ones(3, np.int64),
         np.zeros(1, np.bool_))
    _warm = True
    dt = time.perf_counter() - t0
    log.debug("deep-seed flag kernel ready in %.2f s", dt)
    return dt


__all__ = ["SeedFlag", "deep_spheres", "sphere_sets", "warm"]
