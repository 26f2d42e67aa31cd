"""The fit mode of the final check (:class:`fgs.plan.checks.FinalCheck`, docs/fit.md): every
hypothesis fitted from ``fit_seeds`` reach samples (:meth:`FitCheck.fit`), its seeds' fits
tested with checks (c), (d) and the unseen space in rank order until one is free
(:meth:`FitCheck._batch_fit`), and Q where the fitted pads will touch.

:class:`FitCheck` is the part of :class:`~fgs.plan.checks.FinalCheck` that only fit mode uses;
it reads the attributes FinalCheck's constructor sets (the reach set and its index, the hand,
``fit_kw``, the thresholds, the collision and touch tests).
"""

from __future__ import annotations

import numpy as np

from fgs.geometry.transforms import (
    best_rotation_quaternions,
    fit_rigid,
    quat_to_matrix,
    rigid_correlation,
)
from fgs.hand.fit import fit_hand, surface_of
from fgs.quality.core import closes


def spread_by_approach(approach: np.ndarray, k: int) -> np.ndarray:
    """``(B, k)`` indices into a pool of ``approach (B, P, 3)`` unit palm directions: the first
    (the nearest sample) and then, greedily, the one whose direction is farthest from those
    already chosen — seeds that come at the object from different sides, so that one of them
    may miss what the others hit."""
    b, p = approach.shape[:2]
    k = min(k, p)
    chosen = np.zeros((b, k), np.int64)
    rows = np.arange(b)
    # cosine to the nearest chosen direction so far; chosen entries are excluded
    best = (approach @ approach[:, 0, :, None])[..., 0]
    taken = np.zeros((b, p), bool)
    taken[:, 0] = True
    for j in range(1, k):
        nxt = np.where(taken, np.inf, best).argmin(1)
        chosen[:, j] = nxt
        taken[rows, nxt] = True
        best = np.maximum(best, (approach @ approach[rows, nxt, :, None])[..., 0])
    return chosen


class FitCheck:
    """Fit mode's methods of :class:`fgs.plan.checks.FinalCheck` (a mixin)."""

    def fit(self, contacts: np.ndarray, normals_out: np.ndarray, best: bool = True):
        """:class:`fgs.hand.fit.FitResult` of ``(B, 3, 3)`` contact sets from ``fit_seeds``
        reach samples: of the ``fit_pool`` × ``fit_seeds`` nearest by code, the nearest and
        then those that approach from the most different sides (:func:`spread_by_approach`);
        ``best=False``: every seed's fit."""
        rs = self.reach_set
        k = min(self.fit_seeds, rs.n_samples)
        pool = min(self.fit_pool * k, rs.n_samples)
        near = self.index.nearest(contacts, normals_out, pool)  # (B, pool), nearest first
        # The pool's approach directions from the rigid fits' rotations (by quaternion: a
        # batched SVD of every pool member cost ~7 % of the fit), the palm poses then fitted
        # for the chosen seeds only (the same poses as fitting the whole pool).
        h, _, _ = rigid_correlation(rs.pad_centres[near], contacts[:, None],
                                    rs.pad_normals[near], -normals_out[:, None])
        approach = quat_to_matrix(best_rotation_quaternions(h))[..., :, 2]
        pick = spread_by_approach(approach, k)  # (B, k) into the pool
        idx = near[np.arange(len(near))[:, None], pick]
        palm = fit_rigid(rs.pad_centres[idx], contacts[:, None], rs.pad_normals[idx],
                         -normals_out[:, None])
        surf = None if rs.local_points is None else surface_of(self.hand, rs.local_points[idx])
        return fit_hand(self.hand, contacts, normals_out, palm, rs.joints[idx], surf,
                        best=best, prune_penalty=self._deep_penalty, **self.fit_kw)

    def _deep_penalty(self, palm2obj: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """1 where the hand is already deep in the cloud (:meth:`CloudClearance.deep`), else 0:
        the fit spends its iterations on seeds that may end collision-free."""
        if len(self.checked) == 0:
            return np.zeros(len(joints))
        deep = self.clearance.deep(self._link2obj(palm2obj, joints), self.checked,
                                   self.deep_depth, first=False)
        return (deep >= 0).astype(float)

    def _batch_fit(self, c: np.ndarray, m: np.ndarray, q: np.ndarray):
        """Fit mode: every seed is fitted; the hypothesis takes, in this order of preference,
        the lowest-cost seed whose fit is feasible and collision-free, else feasible, else any.

        The feasible seeds are tested (collision, unseen space, touch) in rank order, a stage
        at a time, and only until a hypothesis has a free one: the choice testing them all
        would make (every seed ranked before a free one was tested and failed; a hypothesis
        without one has all tested), for a fraction of the tests, since the first feasible
        seed decides most hypotheses."""
        b = len(c)
        fits = self.fit(c, m, best=False)
        s_n = len(fits.cost) // b
        feas = fits.feasible(self.position_max, self.normal_max).reshape(b, s_n)
        feas &= (q > 0)[:, None]
        cost = fits.cost.reshape(b, s_n)
        key = cost / (1.0 + cost)  # the order of the rank below
        # each hypothesis' feasible seeds in rank order (the infeasible after them)
        order = np.argsort(np.where(feas, key, np.inf), axis=1, kind="stable")
        n_feas = feas.sum(1)
        tested = np.zeros((b, s_n), bool)
        bad = np.zeros(b * s_n, bool)  # tested and not free
        pen = np.zeros(b * s_n)
        link = np.full(b * s_n, -1)
        elsewhere = np.zeros(b * s_n, bool)
        hidden = np.full(b * s_n, -1, np.int64)
        # In rank order, by stages of growing size: the seeds at positions 0, 1-3, then the
        # rest, of the hypotheses with no free seed yet (each stage's calls cost ~10 ms before
        # their first posture, and most first seeds decide).
        going = np.arange(b)
        for lo, hi in ((0, 1), (1, 4), (4, s_n)):
            pos = np.arange(lo, min(hi, s_n))
            take = pos[None, :] < n_feas[going, None]
            todo = (going[:, None] * s_n + order[going][:, pos])[take]
            if not todo.size:
                break
            self._test_seeds(fits, m, s_n, todo, pen, link, elsewhere, hidden)
            tested.flat[todo] = True
            bad[todo] = (link[todo] >= 0) | elsewhere[todo] | (hidden[todo] >= 0)
            resolved = (tested & ~bad.reshape(b, s_n)).any(1)
            going = going[~resolved[going]]
        free = tested & ~bad.reshape(b, s_n)  # only feasible seeds are tested
        rank = np.where(free, 0.0, np.where(feas, 1.0, 2.0)) * 1e6 + key
        pick = np.arange(b) * s_n + rank.argmin(1)
        f = fits.take(pick)
        touching = f.points - self.fit_kw["standoff"] * m
        q_fit = self.quality(touching, m)
        reason = np.full(b, "", dtype=object)
        weak = ~(q > 0) | ~closes(q_fit, self.q_min)
        if self.normal_margin > 0 and self.mu_margin > 0:
            weak |= ~(self.quality(touching, m, self.mu_margin) > 0)
        elif self.normal_margin > 0:  # no friction left: three contacts never close
            weak[:] = True
        reason[weak] = "no_force_closure"
        reason[(reason == "") & ~feas.any(1)] = "fit"
        reason[(reason == "") & (link[pick] >= 0)] = "collision"
        reason[(reason == "") & elsewhere[pick]] = "touch"
        unseen = (reason == "") & (hidden[pick] >= 0)
        reason[unseen] = "unseen"
        link_out = np.where(unseen, hidden[pick], link[pick])
        return self._records(reason, f.palm2obj, f.joints, pen[pick], link_out,
                             f.position_error, f.normal_error, f.local_points, f.local_normals,
                             f.on_tip, q_fit, self.observed(f.points))

    def _test_seeds(self, fits, m: np.ndarray, s_n: int, todo: np.ndarray, pen: np.ndarray,
                    link: np.ndarray, elsewhere: np.ndarray, hidden: np.ndarray) -> None:
        """Checks (c) and (d) and the unseen test of the seed fits at flat rows ``todo``
        (hypothesis · s_n + seed), written into ``pen, link, elsewhere, hidden`` there."""
        frames = self._link2obj(fits.palm2obj[todo], fits.joints[todo])
        pen[todo], link[todo] = self._violation(frames)
        hidden[todo] = self._unseen_hit(frames)
        # the touch test, the dearest, only where (c) passed: a seed that collides is not
        # free whatever it touches, and collision is its reason (it ranks before touch)
        ok = link[todo] < 0
        todo, frames = todo[ok], frames[ok]
        if not todo.size:
            return
        m_rep = m[todo // s_n]
        ang, tp, tn = self.clearance.touch(frames, self.hand.pad_links, self.touch_distance,
                                           m_rep, back_faces=self.one_sided,
                                           points=self.touch_quality)
        elsewhere[todo] = ang.max(1) > self.touch_normal_max
        if self.touch_quality:
            elsewhere[todo] |= ~closes(self._touch_q(fits.points[todo], m_rep, tp, tn),
                                      self.q_min)

    def _touch_q(self, points: np.ndarray, normals_out: np.ndarray, tp: np.ndarray,
                 tn: np.ndarray) -> np.ndarray:
        """``(n,)`` Q at the cloud points where each posture's distal links will touch: per
        finger the point nearest to the link (``tp, tn (n, 3, 3)``, from
        :meth:`CloudClearance.touch`) and its normal, or the fitted contact where no point is
        within the touch distance."""
        found = np.isfinite(tp).all(-1, keepdims=True)  # a point and its normal, or neither
        fitted = points - self.fit_kw["standoff"] * normals_out
        return self.quality(np.where(found, tp, fitted), np.where(found, tn, normals_out))


__all__ = ["FitCheck", "spread_by_approach"]
