"""One search round for a batch of independent runs, in lockstep (docs/CONVENTIONS.md §6, paper Alg. 1).

Every run owns its generator; the random numbers a round needs are drawn from it up front
(:func:`draw_round`), so a run's result does not depend on which other runs share its batch.
The runs of a batch then advance together, level by level, and each Θ batch of the stochastic
hill climbing (up to :data:`SPECULATE` steps per run, see :func:`hill_climb`) is one vectorised
call for all of them — the only way to make a sequential chain of 400 steps cheap in numpy.

Methods on the same budget (L = levels searched, ``maxiter`` steps per level):

- ``multilevel``: a start on the top level (random, or the first reachable of several random
  ones: :func:`_best_start`); on each lower level the best (by Θ) of the
  children combinations of the level above's result (all of them, or ``children_cap`` sampled
  ones when the product is larger); ``maxiter`` SHC steps per level. A level's result is the
  best grasp visited on it (with small T this is the chain's final state anyway).
- ``flat``: a start on level 0 (chosen as on the top level), then L · ``maxiter`` SHC steps on
  level 0.
- ``random``: L · ``maxiter`` + 1 uniformly random unit triples, the best one kept.

SHC step: one finger (uniform) moves to a neighbour of its node (uniform among siblings ∪
cousins); the move is accepted with Pr = 1 / (1 + exp((Θ(C) − Θ(C')) / T)) (paper Eq. 6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from fgs.plan.space import Evaluation, SearchSpace

METHODS = ("multilevel", "flat", "random")


@dataclass(frozen=True)
class RoundDraws:
    """The random numbers of one run's round (all in [0, 1) unless said)."""

    start: np.ndarray       # (3,) or (S, 3) int64 distinct node ids on the start level
    steps: np.ndarray       # (n_levels, maxiter, 3): finger, neighbour, acceptance
    children: np.ndarray    # (n_levels, cap, 3): sampled children combinations
    triples: np.ndarray     # (E, 3) int64 random unit triples (method random)


@dataclass(frozen=True)
class RoundBatch:
    """The outcome of one round for B runs (finger order F1, F2, F3).

    units (B, 3) int64 level-0 unit ids; ``final`` their Evaluation;
    trace_theta/q/r (B, T) float64 per iteration; trace_level (T,) int64;
    trace_nodes (B, T, 3) int64 node ids on ``trace_level``; evaluations: Θ evaluations made.
    """

    units: np.ndarray
    final: Evaluation
    trace_theta: np.ndarray
    trace_q: np.ndarray
    trace_r: np.ndarray
    trace_level: np.ndarray
    trace_nodes: np.ndarray
    evaluations: int


def draw_round(rng: np.random.Generator, space: SearchSpace, method: str, maxiter: int,
               children_cap: int, start_samples: int = 1) -> RoundDraws:
    """Draw everything one round of ``method`` needs from ``rng``; ``start_samples`` > 1
    draws that many candidate starts (the first is the one a single start would be)."""
    levels = space.start_level() + 1
    start_level = space.start_level() if method == "multilevel" else 0
    start = rng.choice(space.levels[start_level].size, size=3, replace=False).astype(np.int64)
    steps = rng.random((levels, maxiter, 3))
    children = rng.random((levels, children_cap, 3)) if method == "multilevel" else np.zeros(
        (levels, 0, 3))
    if method == "random":
        triples = rng.integers(0, space.levels[0].size, size=(levels * maxiter + 1, 3))
    else:
        triples = np.zeros((0, 3), dtype=np.int64)
    if start_samples > 1 and method != "random":
        # Drawn after the rest, so the steps of a round do not depend on the number of starts.
        more = [rng.choice(space.levels[start_level].size, size=3, replace=False)
                for _ in range(start_samples - 1)]
        start = np.vstack([start, *more]).astype(np.int64)
    return RoundDraws(start=start, steps=steps, children=children, triples=triples)


class _Trace:
    def __init__(self, n: int) -> None:
        self.theta: list[np.ndarray] = []
        self.q: list[np.ndarray] = []
        self.r: list[np.ndarray] = []
        self.level: list[int] = []
        self.nodes: list[np.ndarray] = []
        self.n = n

    def add(self, level: int, nodes: np.ndarray, ev: Evaluation) -> None:
        self.theta.append(ev.theta.copy())
        self.q.append(ev.q.copy())
        self.r.append(ev.r.copy())
        self.level.append(level)
        self.nodes.append(nodes.copy())


def _take(ev: Evaluation, rows: np.ndarray, other: Evaluation, mask: np.ndarray) -> Evaluation:
    """``ev`` with entries ``rows[mask]`` replaced by ``other[mask]`` (other indexed by rows)."""
    out = Evaluation(ev.theta.copy(), ev.q.copy(), ev.r.copy(), ev.sample.copy())
    dst = rows[mask]
    for name in ("theta", "q", "r", "sample"):
        getattr(out, name)[dst] = getattr(other, name)[mask]
    return out


def acceptance(theta: np.ndarray, theta_new: np.ndarray, temperature: float) -> np.ndarray:
    """Eq. 6: Pr = 1 / (1 + exp((Θ(C) − Θ(C'))/T)); inadmissible C' (−inf) is never taken."""
    with np.errstate(invalid="ignore"):
        x = (theta_new - theta) / temperature
    return expit(np.where(np.isnan(x), 0.0, x))


#: SHC steps proposed ahead per chain and evaluated in one batch (see :func:`hill_climb`)
SPECULATE = 8


def _pack(ev: Evaluation) -> np.ndarray:
    """``(B, 4)`` columns θ, q, r, sample of an Evaluation (sample ids are exact in float64)."""
    return np.stack([ev.theta, ev.q, ev.r, ev.sample.astype(float)], 1)


def _unpack(a: np.ndarray) -> Evaluation:
    return Evaluation(a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].astype(np.int64))


def hill_climb(space: SearchSpace, level: int, grasps: np.ndarray, ev: Evaluation,
               steps: np.ndarray, temperature: float, trace: _Trace,
               speculate: int = SPECULATE) -> tuple[np.ndarray, Evaluation]:
    """SHC on ``level`` for B chains: ``grasps (B, 3)``, ``steps (B, n, 3)`` uniforms.
    Returns the best grasp visited per chain and its evaluation.

    Speculative, and exactly the step-by-step chain (:func:`hill_climb_reference`): a step's
    proposal depends only on the current state and that step's uniforms, so the next
    ``speculate`` proposals of each chain are drawn as if every one of them were rejected and
    evaluated in one batch; the chain then advances to its first accepted proposal (or past all
    of them), and the proposals after an accepted one are dropped. Near a local optimum most
    moves are rejected, so one Θ batch serves several steps where the reference spends one per
    step (Θ's fixed cost per call dominates batches of a few grasps). The proposals dropped are
    evaluated but never used; their Θ stays cached.
    """
    lv = space.levels[level]
    n_runs, n = len(grasps), steps.shape[1]
    m = max(1, int(speculate))
    cur = grasps.copy()
    start = _pack(ev)
    state = start.copy()  # (B, 4)
    rec_nodes = np.empty((n_runs, n, 3), np.int64)
    rec_state = np.empty((n_runs, n, 4))
    pos = np.zeros(n_runs, np.int64)
    ahead = np.arange(m)
    while True:
        live = np.flatnonzero(pos < n)
        if not live.size:
            break
        step = pos[live, None] + ahead  # (L, m)
        valid = step < n
        u = steps[live[:, None], np.minimum(step, n - 1)]  # (L, m, 3)
        finger = np.minimum((u[..., 0] * 3).astype(np.int64), 2)
        node = cur[live[:, None], finger]
        count = lv.neighbour_count(node)
        movable = valid & (count > 0)
        li, mj = np.nonzero(movable)
        accept = np.zeros((len(live), m), bool)
        if li.size:
            prop = cur[live[li]].copy()
            pick = lv.neighbours_indptr[node[li, mj]] + np.minimum(
                (u[li, mj, 1] * count[li, mj]).astype(np.int64), count[li, mj] - 1)
            prop[np.arange(li.size), finger[li, mj]] = lv.neighbours[pick]
            new_ev = space.evaluate(level, prop)
            accept[li, mj] = u[li, mj, 2] < acceptance(state[live[li], 0], new_ev.theta,
                                                       temperature)
        taken = accept.any(1)
        first = np.where(taken, accept.argmax(1), valid.sum(1))  # steps before the move
        # The steps up to the move (or the whole look-ahead) keep the current state.
        keep_l, keep_j = np.nonzero(ahead[None, :] < first[:, None])
        rec_nodes[live[keep_l], pos[live[keep_l]] + keep_j] = cur[live[keep_l]]
        rec_state[live[keep_l], pos[live[keep_l]] + keep_j] = state[live[keep_l]]
        if taken.any():
            moved = np.flatnonzero(taken)
            # The accepted proposal's row among the evaluated ones.
            row = np.full((len(live), m), -1)
            row[li, mj] = np.arange(li.size)
            k = row[moved, first[moved]]
            chain = live[moved]
            cur[chain] = prop[k]
            state[chain] = _pack(new_ev)[k]
            at = pos[chain] + first[moved]
            rec_nodes[chain, at], rec_state[chain, at] = cur[chain], state[chain]
        pos[live] += np.where(taken, first + 1, first)
    # The best visited state: the first maximum over the start and the n steps, as a strict
    # improvement test step by step would keep it.
    all_state = np.concatenate([start[:, None], rec_state], 1)
    all_nodes = np.concatenate([grasps[:, None], rec_nodes], 1)
    pick = all_state[..., 0].argmax(1)
    rows = np.arange(n_runs)
    for it in range(n):
        trace.add(level, rec_nodes[:, it], _unpack(rec_state[:, it]))
    return all_nodes[rows, pick].copy(), _unpack(all_state[rows, pick])


def hill_climb_reference(space: SearchSpace, level: int, grasps: np.ndarray, ev: Evaluation,
               steps: np.ndarray, temperature: float, trace: _Trace
               ) -> tuple[np.ndarray, Evaluation]:
    """The step-by-step SHC :func:`hill_climb` must reproduce exactly (the tests compare
    them): one vectorised evaluation per step for the B chains."""
    lv = space.levels[level]
    n_runs = len(grasps)
    rows = np.arange(n_runs)
    cur, cur_ev = grasps.copy(), ev
    best, best_ev = grasps.copy(), ev
    for it in range(steps.shape[1]):
        u = steps[:, it]
        finger = np.minimum((u[:, 0] * 3).astype(np.int64), 2)
        node = cur[rows, finger]
        count = lv.neighbour_count(node)
        movable = count > 0
        pick = lv.neighbours_indptr[node] + np.minimum((u[:, 1] * count).astype(np.int64),
                                                        np.maximum(count - 1, 0))
        prop = cur.copy()
        prop[rows[movable], finger[movable]] = lv.neighbours[pick[movable]]
        sub = rows[movable]
        if len(sub):
            new_ev = space.evaluate(level, prop[sub])
            accept = u[sub, 2] < acceptance(cur_ev.theta[sub], new_ev.theta, temperature)
            cur[sub[accept]] = prop[sub[accept]]
            cur_ev = _take(cur_ev, sub, new_ev, accept)
        better = cur_ev.theta > best_ev.theta
        if better.any():
            best[better] = cur[better]
            best_ev = _take(best_ev, rows, cur_ev, better)
        trace.add(level, cur, cur_ev)
    return best, best_ev


def extend_children(space: SearchSpace, level: int, grasps: np.ndarray, draws: np.ndarray
                    ) -> tuple[np.ndarray, Evaluation]:
    """Best (by Θ) children combination on ``level − 1`` of each grasp ``(B, 3)`` on ``level``.
    ``draws (B, cap, 3)`` uniforms sample ``cap`` combinations when the product is larger."""
    lv = space.levels[level]
    cap = draws.shape[1]
    combos, owner = [], []
    for b, g in enumerate(grasps):
        sets = lv.child_sets(g)
        total = int(np.prod([len(s) for s in sets]))
        if total <= cap:
            mesh = np.meshgrid(*sets, indexing="ij")
            c = np.stack([m.ravel() for m in mesh], axis=1)
        else:
            c = np.stack([s[np.minimum((draws[b, :, j] * len(s)).astype(np.int64), len(s) - 1)]
                          for j, s in enumerate(sets)], axis=1)
        combos.append(c)
        owner.append(np.full(len(c), b))
    allc = np.concatenate(combos)
    who = np.concatenate(owner)
    ev = space.evaluate(level - 1, allc)
    # Per run, the first combination with the largest Θ (−inf ties resolve to the first).
    order = np.lexsort((-np.arange(len(allc)), ev.theta, who))
    last = np.r_[np.flatnonzero(np.diff(who[order])), len(order) - 1]
    pick = order[last]
    return allc[pick], Evaluation(ev.theta[pick], ev.q[pick], ev.r[pick], ev.sample[pick])


def _best_start(space: SearchSpace, level: int, starts: np.ndarray,
                reach_max: float = 0.0) -> np.ndarray:
    """``(B, 3)`` each run's start among its ``starts (B, S, 3)``.

    ``reach_max`` 0: the best by Θ (the first of equals). Otherwise the first admissible one
    whose contacts the hand can take, by the complete code: its
    :meth:`~fgs.reach.query.ReachIndex.complete_residual` below ``reach_max``; else the first
    admissible one; else the first. The draws are uniform, so this start is a uniform draw
    among the reachable triples: Θ still decides the climb, and the runs keep their spread.
    """
    b, k = starts.shape[:2]
    flat = starts.reshape(-1, 3)
    if reach_max <= 0:
        theta = space.evaluate(level, flat).theta
        return starts[np.arange(b), np.argmax(theta.reshape(b, k), axis=1)]
    # Admissible is what a finite Θ means; Θ itself (Q above all) is not needed to choose, and
    # computing it for every draw raised the planner's median time per round 0.060 -> 0.074 s.
    ok = space.admissible(level, flat)
    residual = np.full(len(flat), np.inf)
    if ok.any():
        residual[ok] = space.complete_residual(level, flat[ok])
    score = np.where(ok & (residual < reach_max), 0, np.where(ok, 1, 2)).reshape(b, k)
    return starts[np.arange(b), np.argmin(score, axis=1)]


def run_round(space: SearchSpace, method: str, draws: list[RoundDraws], temperature: float,
              start_reach: float = 0.0) -> RoundBatch:
    """One round of ``method`` for every run in ``draws`` (one entry per run); with several
    starts per run, ``start_reach`` chooses among them (:func:`_best_start`)."""
    if method not in METHODS:
        raise ValueError(f"unknown search method {method!r} (expected one of {METHODS})")
    n_runs = len(draws)
    evals0 = space.evaluations
    trace = _Trace(n_runs)
    start = np.stack([d.start for d in draws])
    if start.ndim == 3:
        start = _best_start(space, space.start_level() if method == "multilevel" else 0, start,
                            start_reach)
    steps = np.stack([d.steps for d in draws])          # (B, L, maxiter, 3)
    levels = steps.shape[1]
    if method == "multilevel":
        level = space.start_level()
        cur = start
        ev = space.evaluate(level, cur)
        trace.add(level, cur, ev)
        children = np.stack([d.children for d in draws])
        for i, lvl in enumerate(range(level, -1, -1)):
            if lvl != level:
                cur, ev = extend_children(space, lvl + 1, cur, children[:, i])
                trace.add(lvl, cur, ev)
            cur, ev = hill_climb(space, lvl, cur, ev, steps[:, i], temperature, trace)
    elif method == "flat":
        cur = start
        ev = space.evaluate(0, cur)
        trace.add(0, cur, ev)
        flat_steps = steps.reshape(n_runs, -1, 3)
        cur, ev = hill_climb(space, 0, cur, ev, flat_steps, temperature, trace)
    else:
        triples = np.stack([d.triples for d in draws])  # (B, E, 3)
        e = triples.shape[1]
        all_ev = space.evaluate(0, triples.reshape(-1, 3))
        theta = all_ev.theta.reshape(n_runs, e)
        for name in ("theta", "q", "r"):
            getattr(trace, name).extend(getattr(all_ev, name).reshape(n_runs, e).T)
        trace.level.extend([0] * e)
        trace.nodes.extend(np.swapaxes(triples, 0, 1))
        best = np.argmax(theta, axis=1)
        flat_idx = np.arange(n_runs) * e + best
        cur = triples[np.arange(n_runs), best]
        ev = Evaluation(all_ev.theta[flat_idx], all_ev.q[flat_idx], all_ev.r[flat_idx],
                        all_ev.sample[flat_idx])
        del levels
    return RoundBatch(
        units=cur,
        final=ev,
        trace_theta=np.stack(trace.theta, axis=1),
        trace_q=np.stack(trace.q, axis=1),
        trace_r=np.stack(trace.r, axis=1),
        trace_level=np.asarray(trace.level, dtype=np.int64),
        trace_nodes=np.stack(trace.nodes, axis=1),
        evaluations=space.evaluations - evals0,
    )


__all__ = ["METHODS", "RoundDraws", "RoundBatch", "draw_round", "run_round", "hill_climb",
           "hill_climb_reference", "extend_children", "acceptance", "SPECULATE"]
