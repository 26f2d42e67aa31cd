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
3–16, but the runs gather on the few best grasps by Θ, and those held worse in the dynamic test
than the climb's wider spread (docs/plan.md, "Small spaces").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from fgs.plan.reserve import candidate_grasps
from fgs.plan.search import RoundBatch
from fgs.plan.space import Evaluation, SearchSpace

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
    def of(cls, space: SearchSpace) -> EnumeratedSpace:
        """Every admissible ordered level-0 grasp of ``space`` with Q > 0 and its Θ = Q − β R
        (Q once per contact set, R per assignment; like the reserve's check, outside the
        space's cache and counters)."""
        g, q, r, _ = candidate_grasps(space)
        order = np.lexsort(g.T[::-1])  # the draws index this list: keep it independent of Θ
        log.info("enumerated space: %d ordered grasps with force closure of %d units",
                 len(g), space.levels[0].size)
        return cls(triples=g[order], theta=(q - space.beta * r)[order])

    def draw(self, rng: np.random.Generator, k: int, temperature: float) -> np.ndarray:
        """``(k,)`` indices into :attr:`triples`, drawn without replacement with probability ∝
        exp(Θ / ``temperature``), in the order drawn; fewer than k triples: all of them, the
        first repeated in the free places."""
        keys = self.theta / temperature + rng.gumbel(size=len(self.theta))
        take = min(k, len(keys))
        top = np.argpartition(-keys, take - 1)[:take] if take < len(keys) else np.arange(take)
        top = top[np.argsort(-keys[top], kind="stable")]
        return np.concatenate([top, np.full(k - take, top[0], np.int64)])

    def round(self, space: SearchSpace, rngs: list[np.random.Generator], k: int,
              temperature: float) -> tuple[RoundBatch, np.ndarray, Evaluation]:
        """One round for the runs of ``rngs``: ``(batch, candidates (B, k, 3), their
        Evaluation over the B·k rows)``. The batch's trace is the k candidates (level 0) and
        its result the first of them, as :func:`fgs.plan.search.run_round` gives a climb's;
        its evaluations are the candidates' new ones."""
        evals0 = space.evaluations
        cands = np.stack([self.triples[self.draw(rng, k, temperature)] for rng in rngs])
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


def enumerated(space: SearchSpace, limit: int, method: str) -> bool:
    """Whether rounds of ``method`` on ``space`` draw from every triple: multilevel rounds on
    a space of at most ``limit`` ordered level-0 triples (0: never, the paper)."""
    return method == "multilevel" and 0 < triple_count(space.levels[0].size) <= limit


__all__ = ["EnumeratedSpace", "enumerated", "triple_count"]
