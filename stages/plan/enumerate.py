"""Rounds on a small space: a round's hypotheses drawn from every triple (docs/plan.md,
"Small spaces").

On a space of a few dozen units the stochastic climb (:mod:`fgs.plan.search`) is the wrong
tool: the spoon's 29 r1 units hold 21 924 ordered triples, of which 216 have force closure and
10 pass the final check, and a climb of 100 steps on each of its 2 levels ended on a grasp
without force closure in 52 of its 313 rounds (seed 7, 100 runs; 18 more fell short of the
margin at the fitted fingers). Finding every closing triple costs less than those climbs, once
per plan, shared by its runs.

With ``plan.enumerate_max`` ≥ the space's count of ordered level-0 triples, a multilevel round
draws its ``round_candidates`` hypotheses without replacement from the admissible triples with
force closure (none: the rounds climb), each with probability ∝ exp(Θ / T), T the
climb's temperature: the Gumbel-top-k draw, the k largest of Θ / T + Gumbel noise from the run's
generator. The best grasps come first, runs still differ, and no round is lost to a climb that
found nothing. The draws of a round do not depend on the other runs of its lockstep batch.

Off by default (``enumerate_max: 0``): on the spoon it takes 1.00 round at seeds 7–9 instead of
3–15, but the runs gather on the few best grasps by Θ, and those held worse in the dynamic test
than the climb's wider spread (docs/plan.md, "Small spaces").

The same draw serves a space whose triples seldom close (:func:`sparse`, on by default,
docs/plan.md "Sparse closure"): fewer than ``plan.sparse_closure`` of its admissible triples have
force closure (:func:`closure_share`), as on a single view, where the climb ends without it in
most rounds. There a run whose climbs ended without force closure ``plan.sparse_rounds`` times in
a row draws from the closing triples for the rest of its rounds: all of them, or those among
``plan.closure_sample`` unordered triples drawn once per plan (:func:`random_triples`), Q
evaluated on at most ``plan.closure_budget`` of those that may close.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from itertools import combinations

import numpy as np

from fgs.plan.reserve import candidate_grasps, closable
from fgs.plan.search import RoundBatch
from fgs.plan.space import Evaluation, SearchSpace
from fgs.rng import run_rng

log = logging.getLogger(__name__)


def triple_count(n: int) -> int:
    """Ordered triples of distinct units among ``n`` (the finger order matters to R)."""
    return n * (n - 1) * (n - 2)


@dataclass(frozen=True)
class EnumeratedSpace:
    """The triples a small space's rounds draw from.

    triples (m, 3) int64 level-0 unit ids (F1, F2, F3), lexicographic; theta (m,) their Θ: every
    admissible ordered triple with force closure (:func:`fgs.plan.reserve.candidate_grasps`).
    """

    triples: np.ndarray
    theta: np.ndarray

    @classmethod
    def of(cls, space: SearchSpace, sample: int = 0, rng: np.random.Generator | None = None,
           budget: int = 0) -> EnumeratedSpace:
        """Every admissible ordered level-0 grasp of ``space`` with Q > 0 and its Θ = Q − β R
        (Q once per contact set, R per assignment; like the reserve's check, outside the
        space's cache and counters). ``sample`` > 0 and fewer than the space's unordered
        triples: only those among ``sample`` unordered triples drawn from ``rng``
        (:func:`random_triples`). ``budget`` > 0: of the triples that may close
        (:func:`fgs.quality.core.may_close`), Q is evaluated on at most that many, drawn from
        ``rng`` (a thin plate's two faces oppose, so most of its triples may close)."""
        _, tri = closable(space, _unordered(space.levels[0].size, sample, rng))
        if 0 < budget < len(tri):
            tri = tri[np.sort(rng.choice(len(tri), budget, replace=False))]
        g, q, r, _ = candidate_grasps(space, tri)
        order = np.lexsort(g.T[::-1])  # the draws index this list: keep it independent of Θ
        log.info("enumerated space: %d ordered grasps with force closure of %d units",
                 len(g), space.levels[0].size)
        return cls(triples=g[order], theta=(q - space.beta * r)[order])

    @cached_property
    def _keys(self) -> tuple[int, np.ndarray]:
        """``(n, keys (m,))``: one int64 per row in base ``n`` (one more than the largest unit
        id), sorted as the rows are; computed once, :meth:`index` asks every failing round."""
        n = int(self.triples.max()) + 1 if len(self.triples) else 1
        return n, (self.triples[:, 0] * n + self.triples[:, 1]) * n + self.triples[:, 2]

    def index(self, triples: np.ndarray) -> np.ndarray:
        """``(m,) int64``: the rows of :attr:`triples` holding the ordered ``triples (m, 3)``,
        −1 for those it does not hold (the rows are lexicographic, so one sorted key each)."""
        t = np.asarray(triples, np.int64).reshape(-1, 3)
        if not len(self.triples) or not len(t):
            return np.full(len(t), -1, np.int64)
        n, keys = self._keys
        inside = ((t >= 0) & (t < n)).all(1)  # a unit beyond the pool's is in no row
        want = np.where(inside, (t[:, 0] * n + t[:, 1]) * n + t[:, 2], -1)
        at = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
        return np.where(inside & (keys[at] == want), at, -1)

    def draw(self, rng: np.random.Generator, k: int, temperature: float,
             exclude: np.ndarray | None = None) -> np.ndarray:
        """``(k,)`` indices into :attr:`triples`, drawn without replacement with probability ∝
        exp(Θ / ``temperature``), in the order drawn; fewer than k triples: all of them, the
        first repeated in the free places. ``exclude`` (e,) int64, distinct: rows not to draw (a
        run's hypotheses the final check has already refused; it would refuse them again),
        unless every row is excluded. The generator advances as without it."""
        keys = self.theta / temperature + rng.gumbel(size=len(self.theta))
        m = len(keys)
        if exclude is not None and 0 < len(exclude) < m:
            keys[exclude] = -np.inf
            m -= len(exclude)
        take = min(k, m)
        top = np.argpartition(-keys, take - 1)[:take] if take < len(keys) else np.arange(take)
        top = top[np.argsort(-keys[top], kind="stable")]
        return np.concatenate([top, np.full(k - take, top[0], np.int64)])

    def round(self, space: SearchSpace, rngs: list[np.random.Generator], k: int,
              temperature: float, exclude: list | None = None
              ) -> tuple[RoundBatch, np.ndarray, Evaluation]:
        """One round for the runs of ``rngs``: ``(batch, candidates (B, k, 3), their
        Evaluation over the B·k rows)``. The batch's trace is the k candidates (level 0) and
        its result the first of them, as :func:`fgs.plan.search.run_round` gives a climb's;
        its evaluations are the candidates' new ones. ``exclude``: per run, None or the
        rows :meth:`draw` passes over."""
        evals0 = space.evaluations
        exclude = [None] * len(rngs) if exclude is None else exclude
        cands = np.stack([self.triples[self.draw(rng, k, temperature, ex)]
                          for rng, ex in zip(rngs, exclude, strict=True)])
        ev = space.evaluate(0, cands.reshape(-1, 3))
        b = len(rngs)
        shaped = [getattr(ev, name).reshape(b, k) for name in ("theta", "q", "r")]
        first = np.arange(b) * k
        batch = RoundBatch(
            units=cands[:, 0].copy(),
            final=Evaluation(ev.theta[first], ev.q[first], ev.r[first], ev.sample[first]),
            trace_theta=shaped[0], trace_q=shaped[1], trace_r=shaped[2],
            trace_level=np.zeros(k, np.int64), trace_nodes=cands,
            evaluations=space.evaluations - evals0)
        return batch, cands, ev


def random_triples(n: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``(≤ count, 3) int64``: unordered triples of distinct units among ``n``, sorted within
    and without repeats, from ``count`` uniform draws (the few draws with a repeated unit or a
    repeated triple are dropped, not drawn again)."""
    t = np.sort(rng.integers(0, n, size=(count, 3)), axis=1)
    t = t[(t[:, 0] < t[:, 1]) & (t[:, 1] < t[:, 2])]
    if n ** 3 >= 2 ** 62 or not len(t):
        return np.unique(t, axis=0)
    # One int64 key per triple orders them as the rows do, so the sorted distinct keys give
    # the rows np.unique(t, axis=0) gives: this function takes 0.5 s on 2·10⁶ draws of 878
    # units instead of 3.5 s (numpy 2.4's np.unique of 2·10⁶ int64 keys took 1.9 s, a sort of
    # them 0.03 s).
    key = np.sort((t[:, 0] * n + t[:, 1]) * n + t[:, 2])
    key = key[np.r_[True, key[1:] != key[:-1]]]
    return np.stack([key // (n * n), key // n % n, key % n], 1)


def _unordered(n: int, count: int, rng: np.random.Generator | None) -> np.ndarray:
    """Every unordered triple of ``n`` units, or ``count`` drawn (:func:`random_triples`) when
    ``count`` > 0 and there are more."""
    if 0 < count < triple_count(n) // 6:
        return random_triples(n, count, rng)
    return np.array(list(combinations(range(n), 3)), np.int64).reshape(-1, 3)


def closure_share(space: SearchSpace, rng: np.random.Generator, probe: int,
                  enough: float = 1.0, chunk: int = 512) -> float:
    """The share of admissible unordered level-0 triples of ``space`` with Q > 0: exact when
    the space has at most ``probe`` unordered triples, else estimated on ``probe`` drawn from
    ``rng``; 0 when none is admissible. Q is evaluated ``chunk`` triples at a time and the count
    stops once the share reaches ``enough`` (the share then returned is the count so far over
    all of them, a lower bound ≥ ``enough``): a dense space is told from a sparse one after a
    chunk or two."""
    admissible, maybe = closable(space, _unordered(space.levels[0].size, probe, rng))
    if not admissible:
        return 0.0
    lv = space.levels[0]
    closing = 0
    for lo in range(0, len(maybe), chunk):
        closing += int((lv.quality(maybe[lo:lo + chunk]) > 0).sum())
        if closing >= enough * admissible:
            break
    return closing / admissible


def sparse(space: SearchSpace, cfg, seed: int, method: str) -> bool:
    """Whether the multilevel rounds on ``space`` draw from its closing triples because the
    climb would seldom find one: fewer than ``cfg.sparse_closure`` of its admissible level-0
    triples close (:func:`closure_share` on ``cfg.closure_probe`` of them, drawn from the plan
    stream ``closure``, so the runs' own generators are untouched)."""
    if method != "multilevel" or cfg.sparse_closure <= 0:
        return False
    share = closure_share(space, run_rng(seed, "plan-closure", 0), cfg.closure_probe,
                          enough=cfg.sparse_closure)
    if share < cfg.sparse_closure:
        log.info("%d level-0 units: %.4f of their admissible triples close (< %g): a run whose "
                 "climbs end without force closure %d rounds in a row draws from the closing "
                 "ones", space.levels[0].size, share, cfg.sparse_closure, cfg.sparse_rounds)
    return share < cfg.sparse_closure


def enumerated(space: SearchSpace, limit: int, method: str) -> bool:
    """Whether rounds of ``method`` on ``space`` draw from every triple: multilevel rounds on
    a space of at most ``limit`` ordered level-0 triples (0: never, the paper)."""
    return method == "multilevel" and 0 < triple_count(space.levels[0].size) <= limit


__all__ = ["EnumeratedSpace", "closure_share", "enumerated", "random_triples", "sparse",
           "triple_count"]
