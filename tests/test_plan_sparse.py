"""Spaces whose triples seldom close (fgs.plan.enumerate.sparse): a run whose climbs keep
ending without force closure draws its rounds from the closing triples; a dense space climbs
exactly as before."""

from __future__ import annotations

import dataclasses
from itertools import combinations

import numpy as np
import pytest

from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.plan.enumerate import EnumeratedSpace, closure_share, random_triples, sparse
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex

CFG = PlanConfig(runs=5, maxiter=30, max_rounds=6, sparse_rounds=2)


def _sphere(z_min, n=240, radius=0.07):
    """Units of a sphere seen from above: a Fibonacci lattice's points with z ≥ z_min (unit
    sphere), outward normals; what one view of a ball gives."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    nrm = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
    nrm = nrm[z >= z_min]
    pts = radius * nrm
    return build_hierarchy(pts, nrm, pts.mean(0), radius, HierarchyConfig()), pts


@pytest.fixture(scope="module")
def cap():
    return _sphere(0.4)  # 72 units, 11 of their 46 952 admissible triples close


@pytest.fixture(scope="module")
def ball():
    return _sphere(-1.0, n=40)


def _setup(tree_pts, reach_set, hand, cfg):
    tree, pts = tree_pts
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    return space, FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig())


def test_random_triples_are_distinct_sorted_and_unique():
    t = random_triples(9, 500, np.random.default_rng(2))
    assert (t[:, 0] < t[:, 1]).all() and (t[:, 1] < t[:, 2]).all()
    assert len(np.unique(t, axis=0)) == len(t) and 0 < len(t) <= 84


@pytest.mark.parametrize("n,count", [(9, 500), (60, 20_000), (400, 50_000)])
def test_random_triples_equal_the_rows_np_unique_gives(n, count):
    # the keyed dedup against the row-wise one it replaces, on the same draws
    rng = np.random.default_rng(n)
    t = np.sort(rng.integers(0, n, size=(count, 3)), axis=1)
    t = t[(t[:, 0] < t[:, 1]) & (t[:, 1] < t[:, 2])]
    got = random_triples(n, count, np.random.default_rng(n))
    assert got.dtype == np.int64 and np.array_equal(got, np.unique(t, axis=0))


@pytest.mark.parametrize("n,count", [(2, 5), (3, 1), (5, 0)])
def test_random_triples_without_a_valid_draw_are_empty(n, count):
    assert random_triples(n, count, np.random.default_rng(0)).shape == (0, 3)


def test_closure_share_counts_the_closing_triples(cap, reach_set, hand):
    space, _ = _setup(cap, reach_set, hand, CFG)
    n = space.levels[0].size
    tri = np.array(list(combinations(range(n), 3)))
    tri = tri[space.admissible(0, tri)]
    exact = (space.levels[0].quality(tri) > 0).mean()
    assert 0 < exact < CFG.sparse_closure
    assert closure_share(space, np.random.default_rng(0), 10 ** 6) == pytest.approx(exact, abs=1e-12)
    estimate = closure_share(space, np.random.default_rng(0), 4096)
    assert estimate < CFG.sparse_closure
    assert sparse(space, CFG, 0, "multilevel") and not sparse(space, CFG, 0, "flat")
    assert not sparse(space, dataclasses.replace(CFG, sparse_closure=0), 0, "multilevel")


def _drawn(run, k):
    """Per round: whether it drew (its trace is its k candidates on level 0)."""
    return [int((run.trace_round == r).sum()) == k and (run.trace_level[run.trace_round == r] == 0)
            .all() for r in range(len(run.rounds))]


def test_runs_draw_from_the_closing_triples_after_their_climbs_fail(cap, reach_set, hand):
    space, check = _setup(cap, reach_set, hand, CFG)
    pool = EnumeratedSpace.of(space)
    res = plan(space, check, CFG, seed=3)
    k, drew = CFG.round_candidates, 0
    for run in res.runs:
        drawn = _drawn(run, k)
        for r, d in enumerate(drawn):
            before = [h.reason for h in run.rounds[:r]]
            streak = next((j for j, x in enumerate(reversed(before)) if x != "no_force_closure"),
                          len(before))
            # a run draws once its last sparse_rounds rounds ended without force closure, and
            # keeps drawing; its drawn hypotheses are closing triples of the space
            assert d == (streak >= CFG.sparse_rounds or (r > 0 and drawn[r - 1]))
            assert not (r > 0 and drawn[r - 1]) or d
            if d:
                drew += 1
                h = run.rounds[r]
                assert h.q > 0
                assert any((pool.triples == h.units).all(1))
    assert drew > 0


def test_sparse_rounds_are_deterministic_and_independent_of_the_batch(cap, reach_set, hand):
    space, check = _setup(cap, reach_set, hand, CFG)
    a = plan(space, check, CFG, seed=5)
    for group in (1, 2):
        g = plan(space, check, dataclasses.replace(CFG, lockstep=group), seed=5)
        for x, y in zip(a.runs, g.runs, strict=True):
            assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds]
            np.testing.assert_array_equal(x.trace_theta, y.trace_theta)


def test_a_dense_space_climbs_as_without_the_rule(ball, reach_set, hand):
    cfg = dataclasses.replace(CFG, runs=3)
    space, check = _setup(ball, reach_set, hand, cfg)
    assert not sparse(space, cfg, 0, "multilevel")
    a = plan(space, check, cfg, seed=4)
    space, check = _setup(ball, reach_set, hand, cfg)
    b = plan(space, check, dataclasses.replace(cfg, sparse_closure=0.0), seed=4)
    for x, y in zip(a.runs, b.runs, strict=True):
        assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds]
        np.testing.assert_array_equal(x.trace_theta, y.trace_theta)


def test_a_sparse_space_is_checked_without_the_normal_margin(cap, reach_set, hand):
    """On a sparse space the final check drops plan.normal_margin_deg: the plan is the one
    with the margin 0, while the margin would have turned away a grasp it chose."""
    cfg = dataclasses.replace(CFG, runs=3, normal_margin_deg=10.0)
    space, check = _setup(cap, reach_set, hand, cfg)
    assert sparse(space, cfg, 3, "multilevel") and check.normal_margin > 0
    bare = check.without_margin()
    assert bare.normal_margin == 0.0 and bare.mu_margin == check.mu and bare is not check
    assert bare.without_margin() is bare and check.normal_margin > 0  # the original is kept
    a = plan(space, check, cfg, seed=3)
    space0, check0 = _setup(cap, reach_set, hand, dataclasses.replace(cfg, normal_margin_deg=0.0))
    b = plan(space0, check0, dataclasses.replace(cfg, normal_margin_deg=0.0), seed=3)
    turned = 0
    for x, y in zip(a.runs, b.runs, strict=True):
        assert [(h.units.tolist(), h.reason) for h in x.rounds] == \
            [(h.units.tolist(), h.reason) for h in y.rounds]
        if x.success:
            h = x.chosen
            turned += check(h.contacts, h.contact_normals, h.q, h.r, h.sample)[0] != ""
    assert any(run.success for run in a.runs) and turned > 0


def test_a_budget_bounds_the_triples_whose_q_is_evaluated(cap, reach_set, hand):
    space, _ = _setup(cap, reach_set, hand, CFG)
    whole = EnumeratedSpace.of(space)
    lv = space.levels[0]
    before = lv.quality.evaluations
    part = EnumeratedSpace.of(space, rng=np.random.default_rng(1), budget=1000)
    assert lv.quality.evaluations - before <= 1000
    # a subset of the closing triples, each with its Θ
    rows = {tuple(t): th for t, th in zip(whole.triples.tolist(), whole.theta, strict=True)}
    assert 0 < len(part.triples) <= len(whole.triples)
    for t, th in zip(part.triples.tolist(), part.theta, strict=True):
        assert rows[tuple(t)] == pytest.approx(th, abs=1e-12)
    again = EnumeratedSpace.of(space, rng=np.random.default_rng(1), budget=1000)
    np.testing.assert_array_equal(part.triples, again.triples)


def test_the_pool_finds_its_rows_by_triple(cap, reach_set, hand):
    space, _ = _setup(cap, reach_set, hand, CFG)
    pool = EnumeratedSpace.of(space)
    np.testing.assert_array_equal(pool.index(pool.triples), np.arange(len(pool.triples)))
    rows = {tuple(t): i for i, t in enumerate(pool.triples.tolist())}  # the scalar reference
    n = space.levels[0].size
    probe = np.random.default_rng(0).integers(0, n, (500, 3))
    probe = np.concatenate([probe, pool.triples[::3]])
    want = [rows.get(tuple(t), -1) for t in probe.tolist()]
    np.testing.assert_array_equal(pool.index(probe), want)
    assert pool.index(np.zeros((0, 3), np.int64)).shape == (0,)


def test_a_draw_passes_over_the_excluded_rows_and_advances_the_generator_alike(cap, reach_set,
                                                                                 hand):
    space, _ = _setup(cap, reach_set, hand, CFG)
    pool = EnumeratedSpace.of(space)
    m, k = len(pool.triples), CFG.round_candidates
    exclude = pool.draw(np.random.default_rng(1), k, 0.01)  # the best ones, say
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    plain, skipping = pool.draw(a, k, 0.01), pool.draw(b, k, 0.01, exclude)
    assert not set(skipping.tolist()) & set(exclude.tolist()) and len(set(skipping.tolist())) == k
    assert set(plain.tolist()) == set(exclude.tolist())
    assert a.random() == b.random()  # the same draws later
    # with a few rows left, those first; with none, as without the exclusion
    left = np.setdiff1d(np.arange(m), [3, 5])
    got = pool.draw(np.random.default_rng(2), k, 0.01, left)
    assert set(got.tolist()) == {3, 5} and len(got) == k
    np.testing.assert_array_equal(pool.draw(np.random.default_rng(2), k, 0.01, np.arange(m)),
                                  pool.draw(np.random.default_rng(2), k, 0.01))
    np.testing.assert_array_equal(pool.draw(np.random.default_rng(2), k, 0.01, exclude[:0]),
                                  pool.draw(np.random.default_rng(2), k, 0.01))


@pytest.mark.parametrize("assignments,thumb", [("all", 1), ("all", None), ("swap", 1),
                                               ("search", 1)])
def test_tried_is_what_a_failing_round_checked(cap, reach_set, hand, assignments, thumb):
    from fgs.plan.rounds import ASSIGNMENT_STAGES, check_staged, reassign, tried

    space, check = _setup(cap, reach_set, hand, CFG)
    lv = space.levels[0]
    pool = EnumeratedSpace.of(space)
    k = CFG.round_candidates
    cands = np.stack([pool.triples[pool.draw(np.random.default_rng(s), k, 0.01)]
                      for s in range(3)])
    cands[1, 2] = cands[1, 0]  # a repeat within a run
    cands[2, 3] = [0, 1, 2]  # a triple without force closure
    ev = space.evaluate(0, cands.reshape(-1, 3))
    seen: list[list] = []

    class Refusing:  # refuses every hypothesis, recording the contacts it was asked about
        def batch(self, contacts, normals_out, q, r, sample):
            seen.append(np.asarray(contacts))
            return [("fit", None)] * len(contacts)

    checked, passed = check_staged(Refusing(), lv, cands, ev)
    reassign(space, Refusing(), cands, ev, checked, passed, ASSIGNMENT_STAGES[assignments], thumb)
    asked = np.concatenate(seen)  # (m, 3, 3): back to unit ids by position
    ids = np.argmin(((asked[:, :, None] - lv.positions[None, None]) ** 2).sum(-1), axis=2)
    got = {tuple(t) for t in ids.tolist()}
    want = set()
    q = ev.q.reshape(3, k)
    for b in range(3):
        want |= {tuple(t) for t in tried(cands[b], q[b], ASSIGNMENT_STAGES[assignments],
                                         thumb).tolist()}
    assert got == want


class _OnlyOne:
    """The real check, but refusing every hypothesis other than one ordered triple's
    (contacts ``only (3, 3)``): its rounds fail until a run draws that one."""

    def __init__(self, check, only):
        self.check, self.only = check, np.asarray(only)

    def __getattr__(self, name):
        return getattr(self.check, name)

    def without_margin(self):
        # the check a sparse space gets (fgs.plan.core), wrapped the same way
        return type(self)(self.check.without_margin(), self.only)

    def with_margin(self, margin):
        return type(self)(self.check.with_margin(margin), self.only)

    def batch(self, contacts, normals_out, q, r, sample):
        out = self.check.batch(contacts, normals_out, q, r, sample)
        hit = np.abs(np.asarray(contacts) - self.only).max((1, 2)) < 1e-12
        return [(reason if h or reason else "fit", al)
                for (reason, al), h in zip(out, hit, strict=True)]


def test_a_drawing_run_does_not_draw_a_triple_its_rounds_refused(cap, reach_set, hand):
    from fgs.plan.rounds import ASSIGNMENT_STAGES, tried

    # without the normal margin: the cap's few closing triples are near the edge of closure,
    # and the test needs one the real check passes
    cfg = dataclasses.replace(CFG, max_rounds=12, runs=4, normal_margin_deg=0.0)
    space, check = _setup(cap, reach_set, hand, cfg)
    lv = space.levels[0]
    pool = EnumeratedSpace.of(space)
    # the one the real check passes with the lowest Θ: the draws, best Θ first, come to it late
    order = np.argsort(pool.theta)
    ok = [reason == "" for reason, _ in check.batch(
        lv.positions[pool.triples[order]], lv.normals[pool.triples[order]],
        *(getattr(space.evaluate(0, pool.triples[order]), f) for f in ("q", "r", "sample")))]
    target = pool.triples[order[ok.index(True)]]
    res = plan(space, _OnlyOne(check, lv.positions[target]), cfg, seed=3)
    k, compared = cfg.round_candidates, 0
    for run in res.runs:
        refused = np.zeros(len(pool.triples), bool)
        for r, d in enumerate(_drawn(run, k)):
            if not d:
                continue
            at = run.trace_contacts[run.trace_round == r]  # (k, 3, 3)
            ids = np.argmin(((at[:, :, None] - lv.positions[None, None]) ** 2).sum(-1), axis=2)
            rows = pool.index(ids)
            assert (rows >= 0).all()
            if refused.any() and (~refused).sum() >= k:  # rows left: none refused before
                assert not refused[rows].any()
                compared += 1
            if run.rounds[r].reason:
                t = pool.index(tried(ids, np.ones(k), ASSIGNMENT_STAGES[cfg.assignments],
                                     cfg.thumb_candidates))
                refused[t[t >= 0]] = True
        # every run comes to the one triple that passes, as its own assignment or another
        assert run.success and set(run.rounds[-1].units.tolist()) == set(target.tolist())
    assert compared > 0


@pytest.mark.parametrize("shape,sparse_closure,why", [
    # climbing rounds only, on a space where they end in force closure: the places after the
    # result hold only closing grasps (fgs.plan.rounds.round_candidates), and the cap's climbs
    # seldom visit one
    ("ball", 0.0, "fit"),
    ("cap", CFG.sparse_closure, "fit"),  # climbs that end without force closure, then draws
    # a dense ball taken as sparse, every refusal read as "no force closure": its climbs refuse
    # closing triples, then the runs draw, and must pass over those too
    ("ball", 1.0, "no_force_closure"),
])
def test_no_round_offers_a_triple_its_run_refused_before(cap, ball, reach_set, hand, monkeypatch,
                                                         shape, sparse_closure, why):
    # every hypothesis refused; what each round's check saw, recorded per round (one run per
    # lockstep group, so the rounds come run by run)
    import fgs.plan.core as core

    cfg = dataclasses.replace(CFG, runs=3, max_rounds=8, lockstep=1,
                              sparse_closure=sparse_closure)
    space, check = _setup(cap if shape == "cap" else ball, reach_set, hand, cfg)
    lv = space.levels[0]
    log: list = []  # per round: (its candidates (k, 3), the triples its checks saw)

    class Refusing(_OnlyOne):
        def batch(self, contacts, normals_out, q, r, sample):
            at = np.asarray(contacts).reshape(-1, 3, 3)
            ids = np.argmin(((at[:, :, None] - lv.positions[None, None]) ** 2).sum(-1), axis=2)
            log[-1][1].update(map(tuple, ids.tolist()))
            return [("no_force_closure" if reason == "no_force_closure" else why, al)
                    for reason, al in super().batch(contacts, normals_out, q, r, sample)]

    staged = core.check_staged

    def recording(check_, level0, cands, ev, tally=None):
        log.append((cands[0].copy(), set()))
        return staged(check_, level0, cands, ev, tally)

    monkeypatch.setattr(core, "check_staged", recording)
    res = plan(space, Refusing(check, np.full((3, 3), np.inf)), cfg, seed=3)
    pool = set(map(tuple, EnumeratedSpace.of(space).triples.tolist()))
    at, offered, drew = 0, 0, 0
    before_drawing: set = set()  # pool triples refused by climbing rounds of runs that drew
    for run in res.runs:
        assert not run.success
        refused: set = set()
        drawn = _drawn(run, cfg.round_candidates)
        for r, d in enumerate(drawn):
            cands, seen = log[at]
            at += 1
            first = tuple(cands[0].tolist())
            for j in range(0 if d else 1, len(cands)):
                t = tuple(cands[j].tolist())
                if j and t == first:
                    continue  # a free place repeats the round's result
                if not (d and pool <= refused):
                    assert t not in refused, (run.run, r, j, t)
                offered += bool(refused)
            drew += bool(d)
            # the round's record counts each triple its checks saw once (drawn or climbed)
            assert run.rounds[r].checked.sum() == len(seen), (run.run, r)
            if not d and any(drawn):
                before_drawing |= seen & pool
            refused |= seen
    assert at == len(log) and offered > 0
    assert (drew > 0) == (sparse_closure > 0)
    if shape == "ball" and sparse_closure > 0:
        assert before_drawing  # the draws had climbing rounds' refusals to pass over
