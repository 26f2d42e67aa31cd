"""The planner's pure core: runs of rounds of the multilevel search, each round ending with the
final checks (docs/CONVENTIONS.md §6). No files, no CLI: arrays and records in, a :class:`PlanResult` out.

A run repeats rounds — each from a new random start — until a hypothesis passes the checks or
``max_rounds`` is exhausted; the latter is a failed run with its reason, not an error. A small
space without any force-closure triple (:meth:`SearchSpace.closure_exists`) fails every run at
once, with no rounds. Run i draws
every random number from its own generator ``fgs.rng.run_rng(seed, "plan", i)``.

Runs advance in lockstep (see :mod:`fgs.plan.search`): the round's wall time is shared by the
runs in it, so a hypothesis' ``time_s`` is the batch round time divided by the runs that took
part (the throughput figure; one run alone pays numpy's per-call overhead on every step).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fgs.errors import NoResultError
from fgs.plan.checks import REASONS, FinalCheck, normal_turn
from fgs.plan.config import PlanConfig
from fgs.plan.enumerate import EnumeratedSpace, enumerated, sparse
from fgs.plan.rounds import ASSIGNMENT_STAGES, check_staged, reassign, round_candidates, tried
from fgs.plan.search import draw_round, run_round
from fgs.plan.space import Evaluation, SearchSpace
from fgs.quality.config import QualityConfig
from fgs.rng import run_rng

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Hypothesis:
    """One round's level-0 grasp hypothesis (finger order F1, F2, F3; object frame).

    units (3,) int64 unit ids; contacts (3, 3) m; contact_normals (3, 3) unit, outward;
    theta, q, r: Θ, Q = ε, R; sample: nearest reachability sample (−1 if none);
    palm2obj (4, 4) the final check's palm pose; joints (8,) rad (the fitted posture, or the
    sample's with ``plan.final_check: code``); penetration: m, the deepest cloud point inside a
    checked link (0 when not checked; with ``plan.clearance_surface``, for the non-distal links
    the deepest overlap with a point's tangent disc); reason: '' = passed, else one of
    ``fgs.plan.checks.REASONS``; time_s: the round's share of wall time, s;
    fit_position_error (3,) m, fit_normal_error (3,) rad: per finger, how far the posed finger
    surface is from its contact; local_points, local_normals (3, 3): where each finger touches,
    in its distal link's frame (m, unit; NaN when unknown); on_tip (3,) bool: on the tip round;
    q_fit: Q at the posed fingers' contacts; observed_gap (3,) m: each posed finger's touching
    point to the nearest cloud point (NaN: unknown); contact_observed (3,) bool: that gap is
    within ``plan.observed_distance`` (the contact lies on observed surface); checked
    (len(REASONS),) int64: how many hypotheses the round's final check judged, by verdict in
    the order of ``fgs.plan.checks.REASONS`` (every candidate and finger assignment it
    tried, each distinct triple of the run once; −1: not recorded).
    """

    units: np.ndarray
    contacts: np.ndarray
    contact_normals: np.ndarray
    theta: float
    q: float
    r: float
    sample: int
    palm2obj: np.ndarray
    joints: np.ndarray
    penetration: float
    reason: str
    time_s: float
    fit_position_error: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    fit_normal_error: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    local_points: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    local_normals: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    on_tip: np.ndarray = field(default_factory=lambda: np.zeros(3, bool))
    q_fit: float = 0.0
    observed_gap: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    contact_observed: np.ndarray = field(default_factory=lambda: np.zeros(3, bool))
    checked: np.ndarray = field(default_factory=lambda: np.full(len(REASONS), -1, np.int64))

    @property
    def passed(self) -> bool:
        return self.reason == ""


@dataclass(frozen=True)
class RunResult:
    """One run: its rounds, the per-iteration trace of every round, and its outcome.

    trace_theta/q/r (T,) float64 (−inf / inf for inadmissible states), trace_level (T,) int64,
    trace_round (T,) int64, trace_contacts (T, 3, 3) float64 m: the current grasp's contacts.
    """

    run: int
    success: bool
    reason: str
    rounds: tuple[Hypothesis, ...]
    trace_theta: np.ndarray
    trace_q: np.ndarray
    trace_r: np.ndarray
    trace_level: np.ndarray
    trace_round: np.ndarray
    trace_contacts: np.ndarray
    evaluations: int
    time_s: float

    @property
    def chosen(self) -> Hypothesis | None:
        return self.rounds[-1] if self.success else None


@dataclass(frozen=True)
class PlanResult:
    """All runs of one plan: method, levels searched and the searched space's unit count.

    searched : ``units``, or ``units+reserve`` when no grasp of the units passed the final
    check and the space's reserve was searched with them (:mod:`fgs.plan.reserve`)
    """

    method: str
    levels: int
    units: int
    runs: tuple[RunResult, ...] = field(default_factory=tuple)
    searched: str = "units"

    @property
    def success_rate(self) -> float:
        return float(np.mean([r.success for r in self.runs])) if self.runs else 0.0

    @property
    def rounds_mean(self) -> float:
        """Mean rounds until a hypothesis passed, over successful runs (nan if none)."""
        ok = [len(r.rounds) for r in self.runs if r.success]
        return float(np.mean(ok)) if ok else float("nan")

    @property
    def time_per_round_s(self) -> float:
        n = sum(len(r.rounds) for r in self.runs)
        return sum(r.time_s for r in self.runs) / n if n else float("nan")

    @property
    def verdicts(self) -> dict[str, int]:
        """Every hypothesis the rounds' final checks judged, by verdict (``passed``, then the
        reasons of :data:`fgs.plan.checks.REASONS`), over the rounds that recorded them (empty
        when none did)."""
        rows = [h.checked for r in self.runs for h in r.rounds if (h.checked >= 0).all()]
        return verdict_totals(np.array(rows), REASONS) if rows else {}


def verdict_totals(rows: np.ndarray, names) -> dict[str, int]:
    """``{verdict: count}`` summed over the recorded rows of ``rows (n, len(names))`` (a row
    holding −1 is not recorded and left out), ``names`` the columns' reasons ('' = passed)."""
    rows = np.asarray(rows, np.int64).reshape(-1, len(names))
    kept = rows[(rows >= 0).all(1)]
    return {name or "passed": int(t) for name, t in zip(names, kept.sum(0), strict=True)}


def make_space(hierarchy, reach_index, cfg: PlanConfig, quality: QualityConfig,
               cloud: np.ndarray | None = None, scan: bool = False,
               check: FinalCheck | None = None) -> SearchSpace:
    """The hierarchy prepared for the search; one-line error when it has fewer than 3 units.

    ``cloud`` (n, 3) m, the object's points: with ``cfg.access`` the units no fingertip can get
    to (:mod:`fgs.plan.access`) are left out of the search (None: every unit is searched).
    ``scan``: the cloud is a depth scan (estimated normals): ``cfg.closure_first`` does not apply.
    ``check``: the final check the plan will use; with the fit check its seeds' deep flag
    enters Θ (``cfg.deep_seed_penalty``; None: the space has no flag)."""
    n_units = len(hierarchy.levels[0].positions) if hierarchy.levels else 0
    if n_units < 3:
        # A valid hierarchy that supports no 3-finger grasp: no result, not bad input.
        raise NoResultError(
            f"the hierarchy has {n_units} fingertip unit(s); a 3-finger grasp needs at least 3 "
            "(re-run `fgs extract` with a smaller fingertip or a denser cloud)"
        )
    blocked = None
    if cloud is not None and cfg.access:
        from fgs.plan.access import blocked_levels, blocked_units

        units = hierarchy.levels[0]
        unit_blocked = blocked_units(cloud, units.positions, units.normals, cfg.access_radius,
                                     cfg.access_height_min, cfg.access_height_max)
        log.info("access: %d of %d units blocked", int(unit_blocked.sum()), n_units)
        if n_units - int(unit_blocked.sum()) >= 3:
            blocked = blocked_levels(hierarchy, unit_blocked)
        else:
            log.warning("access: fewer than 3 units are free; searching all %d", n_units)
    # a scan's normals are estimated: there a barely closing grasp is as likely not to close,
    # and ranking it above every other grasp made the noisy and one-view scans worse (docs/plan.md)
    first = cfg.closure_first and not scan
    penalty = (cfg.deep_seed_penalty, cfg.deep_seed_penalty_upper)
    flag = check.seed_flag(cfg.deep_seeds) if check is not None and max(penalty) > 0 else None
    return SearchSpace(hierarchy, reach_index, beta=cfg.beta, mu=quality.friction,
                       k=quality.cone_edges, min_distance=cfg.min_contact_distance,
                       signed=cfg.q_signed, blocked=blocked,
                       closure_penalty=1.0 if first else 0.0, seed_flag=flag,
                       seed_penalty=penalty)


def plan(
    space: SearchSpace,
    check: FinalCheck,
    cfg: PlanConfig,
    seed: int,
    runs: int | Sequence[int] | None = None,
    method: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> PlanResult:
    """Plan ``runs`` (a count, or explicit run indices; default ``cfg.runs``) with ``method``
    (default ``cfg.method``). ``progress(n)`` is called as n runs finish."""
    method = method or cfg.method
    run_ids = list(range(cfg.runs if runs is None else runs)) if not isinstance(
        runs, Sequence) else list(runs)
    results: list[RunResult] = []
    # Groups of plan.lockstep runs: a run's result does not depend on its group, only the
    # speed (larger groups share numpy's per-call cost) and the memory of the traces do.
    for lo in range(0, len(run_ids), cfg.lockstep):
        results += _plan_group(space, check, cfg, seed, run_ids[lo:lo + cfg.lockstep], method,
                               progress)
    flag = space.seed_flag
    if flag is not None and getattr(flag, "asked", 0):
        log.info("deep seeds: %d of the %d closing grasps evaluated so far flagged (%.2f s)",
                 flag.flagged, flag.asked, flag.seconds)
    return PlanResult(method=method, levels=space.start_level() + 1,
                      units=space.levels[0].size, runs=tuple(results))


def _rows(source: EnumeratedSpace, triples) -> set:
    """The rows of ``source``'s triples among ``triples`` (ordered, any iterable of
    3-tuples), as a set of ints."""
    rows = source.index(np.array(list(triples), np.int64).reshape(-1, 3))
    return set(rows[rows >= 0].tolist())


def _space_margin(space: SearchSpace, check: FinalCheck, radius: float,
                  sparse_space: bool) -> FinalCheck:
    """``check`` with the normal margin this space gets: none on a sparse space (its closing
    triples lie near the edge of closure: a single view's silhouette contacts, which the bunny's
    one view realized stable without it; docs/fit.md, "A margin in the normals"), else with
    ``radius`` > 0 at most the median over its level-0 units of
    :func:`fgs.plan.checks.normal_turn` (unchanged without cloud normals)."""
    if getattr(check, "normal_margin", 0.0) <= 0:
        return check
    if sparse_space:
        log.info("sparse space: check (a) without the normal margin")
        return check.without_margin()
    cl = check.clearance
    if radius <= 0 or cl.normals is None or cl.tree is None:
        return check
    lv = space.levels[0]
    turn = float(np.median(normal_turn(lv.positions, lv.normals, cl.tree, cl.normals, radius)))
    margin = min(check.normal_margin, turn)
    log.info("%d level-0 units: their normals turn a median %.1f deg within %.1f mm, check (a)'s "
             "margin %.1f deg", lv.size, np.degrees(turn), radius * 1e3, np.degrees(margin))
    return check.with_margin(margin)


def _plan_group(space: SearchSpace, check: FinalCheck, cfg: PlanConfig, seed: int,
                run_ids: list[int], method: str,
                progress: Callable[[int], None] | None) -> list[RunResult]:
    """The runs ``run_ids`` of :func:`plan`, advanced together round by round."""
    rngs = {i: run_rng(seed, "plan", i) for i in run_ids}
    rounds: dict[int, list[Hypothesis]] = {i: [] for i in run_ids}
    traces: dict[int, list[tuple]] = {i: [] for i in run_ids}
    evals = dict.fromkeys(run_ids, 0)
    times = dict.fromkeys(run_ids, 0.0)
    done: dict[int, tuple[bool, str]] = {}
    active = list(run_ids)
    level0 = space.levels[0]
    exists, checked_triples = space.closure_exists()
    if not exists:
        # check (a) needs Q > 0 of a level-0 triple: no round can pass, so none is run
        reason = (f"no force closure: none of the {checked_triples} admissible triples of the "
                  f"{level0.size} level-0 units has Q > 0")
        log.info("%s; %d runs not searched", reason, len(run_ids))
        active = []
        for i in run_ids:
            done[i] = (False, reason)
    # a small space's rounds draw from every triple; on a space whose triples seldom close, a
    # run whose climbs keep ending without force closure draws from its closing ones
    # (fgs.plan.enumerate)
    small, enum, pool = enumerated(space, cfg.enumerate_max, method), None, None
    few = bool(active) and not small and sparse(space, cfg, seed, method)
    check = _space_margin(space, check, cfg.normal_margin_radius, few)
    streak = dict.fromkeys(run_ids, 0)  # rounds in a row ended without force closure
    # per run, the ordered triples its failing rounds checked: the check is a function of the
    # ordered triple, so a round that came back to one would fail it again (the plane's one
    # view re-drew its best few by Θ up to 7 times in 100 rounds; the spoon's climbs offered
    # a refused triple in 12 % of their later places); the same as rows of a drawing run's pool
    # (row ids, not a mask of the pool: ≤ ~21 per failing round; 100 runs failing 100 rounds
    # hold ~40 MB of these sets, measured with tracemalloc)
    refused: dict[int, set] = {}
    refused_rows: dict[int, set] = {}
    for rnd in range(cfg.max_rounds):
        if not active:
            break
        t0 = time.perf_counter()
        if small and enum is None:  # in the first round's time: its runs share the cost
            enum = EnumeratedSpace.of(space)
            small = len(enum.triples) > 0
        # once a run's climbs have failed that often, it draws for the rest of its rounds
        drawing = active if small else \
            [i for i in active if few and streak[i] >= cfg.sparse_rounds]
        if drawing and not small and pool is None:  # once, in the time of the first to need it
            pool = EnumeratedSpace.of(space, cfg.closure_sample, run_rng(seed, "plan-closure", 1),
                                      cfg.closure_budget)
            few = len(pool.triples) > 0
            drawing = drawing if few else []
        parts = []  # (runs, batch, candidates (B, k, 3), their Evaluation)
        source = enum if small else pool
        if drawing:
            for i in drawing:
                if i not in refused_rows:
                    refused_rows[i] = _rows(source, refused.get(i, ()))
            parts.append((drawing, *source.round(
                space, [rngs[i] for i in drawing], cfg.round_candidates, cfg.temperature,
                [np.fromiter(refused_rows[i], np.int64, len(refused_rows[i]))
                 for i in drawing])))
        drawn = set(drawing)
        climbing = [i for i in active if i not in drawn]
        if climbing:
            draws = [draw_round(rngs[i], space, method, cfg.maxiter, cfg.children_cap,
                                cfg.start_samples)
                     for i in climbing]
            batch = run_round(space, method, draws, cfg.temperature, cfg.start_reach)
            parts.append((climbing, batch, *round_candidates(
                space, batch, cfg.round_candidates, cfg.round_neighbours,
                [refused.get(i) for i in climbing], cfg.neighbour_contacts)))
        active = [i for part in parts for i in part[0]]  # in the order of their candidates
        of_run = {i: (part[1], b) for part in parts for b, i in enumerate(part[0])}
        cands = np.concatenate([part[2] for part in parts])  # (B, k, 3)
        ev = parts[0][3] if len(parts) == 1 else Evaluation(*(
            np.concatenate([getattr(part[3], f) for part in parts])
            for f in ("theta", "q", "r", "sample")))
        new_evals = sum(part[1].evaluations for part in parts)
        b_n, k = cands.shape[:2]
        flat = cands.reshape(-1, 3)
        tally = np.zeros((b_n, len(REASONS)), np.int64)
        checked, passed = check_staged(check, level0, cands, ev, tally)
        first_cands, first_q = cands, ev.q.reshape(b_n, k)  # before other assignments
        if cfg.assignments != "search":
            cands, ev, checked, passed = reassign(space, check, cands, ev, checked, passed,
                                                  ASSIGNMENT_STAGES[cfg.assignments],
                                                  cfg.thumb_candidates, tally)
            flat = cands.reshape(-1, 3)
        # The first passing candidate, in order of Θ (the level-0 result first), else that one.
        pick = np.where(passed.any(1), passed.argmax(1), 0)
        outcomes = []
        for b in range(b_n):
            j = b * k + pick[b]
            u = flat[j]
            outcomes.append((u, level0.positions[u], level0.normals[u], *checked[j],
                             (float(ev.theta[j]), float(ev.q[j]), float(ev.r[j]),
                              int(ev.sample[j]))))
        share = (time.perf_counter() - t0) / len(active)
        per_run_evals = new_evals / len(active)
        still = []
        for b, i in enumerate(active):
            u, contacts, normals, reason, al, (theta, q, r, sample) = outcomes[b]
            rounds[i].append(Hypothesis(
                units=u.copy(), contacts=contacts, contact_normals=normals,
                theta=theta, q=q, r=r, sample=sample,
                palm2obj=al.palm2obj, joints=al.joints, penetration=al.penetration,
                reason=reason, time_s=share, fit_position_error=al.position_error,
                fit_normal_error=al.normal_error, local_points=al.local_points,
                local_normals=al.local_normals, on_tip=al.on_tip, q_fit=al.q_fit,
                observed_gap=np.asarray(al.observed_gap, float),
                contact_observed=np.asarray(al.observed_gap) <= cfg.observed_distance,
                checked=tally[b].copy(),
            ))
            lv_pos = [space.levels[lv].positions for lv in range(space.n_levels)]
            batch, j = of_run[i]
            contacts_trace = np.stack([lv_pos[lv][nodes] for lv, nodes in
                                       zip(batch.trace_level, batch.trace_nodes[j], strict=True)])
            traces[i].append((batch.trace_theta[j], batch.trace_q[j], batch.trace_r[j],
                              batch.trace_level, np.full(len(batch.trace_level), rnd),
                              contacts_trace))
            if reason:
                t = tried(first_cands[b], first_q[b], ASSIGNMENT_STAGES[cfg.assignments],
                          cfg.thumb_candidates)
                refused.setdefault(i, set()).update(map(tuple, t.tolist()))
                if i in refused_rows:
                    rows = source.index(t)
                    refused_rows[i].update(rows[rows >= 0].tolist())
            if streak[i] < cfg.sparse_rounds:
                streak[i] = streak[i] + 1 if reason == "no_force_closure" else 0
            evals[i] += int(round(per_run_evals))
            times[i] += share
            if reason == "":
                done[i] = (True, "")
            elif rnd == cfg.max_rounds - 1:
                done[i] = (False, f"no hypothesis passed in {cfg.max_rounds} rounds "
                                  f"(last: {reason})")
            else:
                still.append(i)
        if progress is not None and len(still) < len(active):
            progress(len(active) - len(still))
        log.debug("round %d: %d of %d runs still searching", rnd, len(still), len(active))
        active = still
    results = []
    for i in run_ids:
        success, reason = done[i]
        if not traces[i]:  # no round run
            traces[i].append((np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                              np.zeros(0, np.int64), np.zeros((0, 3, 3))))
        parts = list(zip(*traces[i], strict=True))
        results.append(RunResult(
            run=i, success=success, reason=reason, rounds=tuple(rounds[i]),
            trace_theta=np.concatenate(parts[0]), trace_q=np.concatenate(parts[1]),
            trace_r=np.concatenate(parts[2]), trace_level=np.concatenate(parts[3]),
            trace_round=np.concatenate(parts[4]), trace_contacts=np.concatenate(parts[5]),
            evaluations=evals[i], time_s=times[i],
        ))
    return results


__all__ = ["Hypothesis", "RunResult", "PlanResult", "make_space", "plan", "verdict_totals"]
