"""The reserve of a small fingertip space: searched when no grasp of the units can pass.

``fgs extract`` adds convex-ridge units to a space (``extract.strip_ridge: fallback``) only
when no triple of its units is in force closure. That test knows Q, not the hand: a space can
hold closing triples that no posture of the hand can take. Measured on bunny r2 at seed 8:
17 units, 16 closing triples, and every one of them failed the final check (collision or fit)
in 100 rounds of every run, so the row found no grasp where the ridges give 96 % stable. So a
space small enough for the closure test to enumerate (≤ 64 units) that does close keeps the
ridge units it would gain in **reserve** (``extract.ridge_reserve``), ``fgs hierarchy`` builds
the hierarchy with them as well (``Hierarchy.widened``), and before any round the planner asks
the question the closure test stood in for: does some grasp of the units pass the final check?

:func:`passable` answers it exactly, as the search would: every admissible level-0 grasp with
Q > 0 (every finger assignment of every unordered triple), best Θ first, in growing chunks,
through the same :class:`fgs.plan.checks.FinalCheck`, until one passes. Only a space without
one pays for all of them, and those are small: beyond :data:`CHECK_MAX` hypotheses the space is
taken to pass (the bunny's 16 closing triples are 96). :func:`choose_space` then searches the
units when they pass, and the units with the reserve when they do not.

The rounds themselves are unchanged: the check is a function of its hypothesis, so a space that
passes is searched exactly as before (the check's memo only remembers what it was asked).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from itertools import combinations, permutations

import numpy as np

from fgs.errors import NoResultError

log = logging.getLogger(__name__)

#: the largest number of hypotheses :func:`passable` checks before it takes the space to pass
CHECK_MAX = 1536

#: the chunks :func:`passable` checks, best Θ first (the first decides a space that passes)
CHUNKS = (8, 32, 128, 512)

#: ``PlanResult.searched`` values
UNITS, RESERVE = "units", "units+reserve"


def closable(space, triples: np.ndarray) -> tuple[int, np.ndarray]:
    """``(admissible, closable (C, 3) int64)``: how many of the unordered level-0 ``triples
    (T, 3)`` of ``space`` are admissible, and those of them whose normals do not rule closure out
    (:func:`fgs.quality.core.may_close`), in their order."""
    tri = np.asarray(triples, np.int64).reshape(-1, 3)
    tri = tri[space.admissible(0, tri)] if len(tri) else tri
    admissible = len(tri)
    return admissible, (tri[space.levels[0].quality.may_close(tri)] if len(tri) else tri)


def candidate_grasps(space, triples: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(grasps (G, 3) int64, q (G,), r (G,), sample (G,))``: every admissible ordered
    level-0 grasp of ``space`` (a :class:`fgs.plan.space.SearchSpace`) with Q > 0, best Θ =
    Q − β R first; of the unordered ``triples (T, 3)`` only when given, which must already be
    :func:`closable` ones. Computed without the space's cache, so its counters stay the
    search's."""
    lv = space.levels[0]
    # admissibility and Q are functions of the contact set: decided on the unordered triples,
    # then every finger assignment of those that close (R is not: it is per assignment);
    # triples whose normals rule closure out skip ε, exactly
    tri = closable(space, np.array(list(combinations(range(lv.size), 3)), np.int64))[1] \
        if triples is None else np.asarray(triples, np.int64).reshape(-1, 3)
    # ... and so do those with a normal too far out of the contacts' plane: the same grasps,
    # ε on a quarter of the triples the normals' test keeps on plane r1, and 0.11 s of ε
    # instead of 5.2 s on a thin disc's pool (fgs.quality.core.plane_may_close)
    q = np.zeros(len(tri))
    keep = lv.quality.plane_may_close(tri)
    if keep.any():
        q[keep] = lv.quality(tri[keep])
    tri, q = tri[q > 0], q[q > 0]
    if not len(tri):
        return tri, q, np.zeros(0), np.zeros(0, np.int64)
    perms = np.array(list(permutations(range(3))), np.int64)
    g = tri[:, perms].reshape(-1, 3)
    q = np.repeat(q, len(perms))
    r, sample = space.reach_index.query(lv.positions[g], lv.normals[g])
    order = np.lexsort((np.arange(len(g)), -(q - space.beta * r)))
    return g[order], q[order], np.asarray(r)[order], np.asarray(sample, np.int64)[order]


def passable(space, check, check_max: int = CHECK_MAX) -> tuple[bool, int]:
    """``(passes, checked)``: whether some grasp of ``space``'s units passes ``check`` (a
    :class:`fgs.plan.checks.FinalCheck`), and how many hypotheses were checked to decide it.
    A space of more units than ``space.ENUMERATE_UNITS`` is not tried: ``(True, 0)``, as the
    closure test takes it to close; so is one with more than ``check_max`` candidate grasps
    once that many have failed."""
    if space.levels[0].size > space.ENUMERATE_UNITS:
        return True, 0
    g, q, r, sample = candidate_grasps(space)
    lv = space.levels[0]
    ends = [int(e) for e in np.cumsum(CHUNKS) if e < check_max] + [int(check_max)]
    checked = 0
    for lo, hi in zip([0, *ends[:-1]], ends, strict=True):
        rows = slice(lo, min(hi, len(g)))
        if rows.start >= rows.stop:
            break
        res = check.batch(lv.positions[g[rows]], lv.normals[g[rows]], q[rows], r[rows],
                          sample[rows])
        checked += len(res)
        if any(reason == "" for reason, _ in res):
            return True, checked
    return len(g) > check_max, checked


def choose_space(hierarchy, make: Callable, check,
                 check_max: int = CHECK_MAX) -> tuple[object, str]:
    """``(space, searched)``: the search space over ``hierarchy``'s units, or over the units
    and the reserve (``hierarchy.widened``) when no grasp of the units passes ``check``.
    ``make(hierarchy) -> SearchSpace`` builds a space as the planner does
    (:func:`fgs.plan.core.make_space` with its configuration); ``searched`` is
    :data:`UNITS` or :data:`RESERVE`; ``check_max``: as :func:`passable`."""
    wide = getattr(hierarchy, "widened", None)
    if wide is None:
        return make(hierarchy), UNITS
    try:
        space = make(hierarchy)
    except NoResultError:  # fewer than three units: the reserve is the only chance
        log.info("reserve: the units alone cannot give a grasp; searching them with the "
                 "%d reserve units", wide.n_units - hierarchy.n_units)
        return make(wide), RESERVE
    t0 = time.perf_counter()
    ok, checked = passable(space, check, check_max)
    took = time.perf_counter() - t0
    if ok:
        log.info("reserve: a grasp of the %d units passes the final check (%d checked, %.2f s);"
                 " the %d reserve units stay out", hierarchy.n_units, checked, took,
                 wide.n_units - hierarchy.n_units)
        return space, UNITS
    log.info("reserve: none of the %d grasps of the %d units passes the final check (%.2f s); "
             "searching them with the %d reserve units", checked, hierarchy.n_units, took,
             wide.n_units - hierarchy.n_units)
    return make(wide), RESERVE


__all__ = ["passable", "choose_space", "candidate_grasps", "closable", "CHECK_MAX", "UNITS", "RESERVE"]
