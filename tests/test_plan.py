"""The multilevel search (docs/CONVENTIONS.md §6): Eq. 6 acceptance, level order, success on simple shapes,
determinism, the baselines' budgets, failed runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgs.errors import NoResultError
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.plan.search import acceptance, hill_climb, hill_climb_reference
from fgs.plan.space import Evaluation, LevelSpace
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex

FAST = PlanConfig(runs=20, maxiter=30, max_rounds=15)


def _shape(mesh, n_points=3000, every=10):
    pts, faces = trimesh.sample.sample_surface_even(mesh, n_points, seed=1)
    normals = mesh.face_normals[faces]
    c = pts.mean(0)
    radius = float(np.linalg.norm(pts - c, axis=1).max())
    tree = build_hierarchy(pts[::every], normals[::every], c, radius, HierarchyConfig())
    return tree, pts


@pytest.fixture(scope="module")
def sphere():
    return _shape(trimesh.creation.icosphere(4, radius=0.07))


@pytest.fixture(scope="module")
def box():
    return _shape(trimesh.creation.box(extents=(0.07, 0.07, 0.195)))


def _setup(shape, reach_set, hand, cfg=FAST):
    tree, pts = shape
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    check = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig())
    return space, check


# --- Eq. 6 --------------------------------------------------------------------------------------
class _TwoStateSpace:
    """Finger 0 toggles between nodes 0 and 1 (the only neighbours); Θ(C) = gap · C[0]."""

    def __init__(self, gap: float) -> None:
        self.gap = gap
        indptr = np.array([0, 1, 2, 2, 2])
        self.levels = (LevelSpace(positions=np.zeros((4, 3)), normals=np.zeros((4, 3)),
                                  neighbours_indptr=indptr, neighbours=np.array([1, 0]),
                                  children_indptr=np.zeros(5, np.int64),
                                  children=np.zeros(0, np.int64), quality=None),)

    def evaluate(self, level, grasps):
        theta = self.gap * grasps[:, 0].astype(float)
        return Evaluation(theta, theta.copy(), np.zeros(len(grasps)),
                          np.zeros(len(grasps), np.int64))


class _Trace:
    def __init__(self):
        self.nodes = []

    def add(self, level, nodes, ev):
        self.nodes.append(nodes.copy())


@pytest.mark.parametrize("gap", [0.0, 0.005, 0.01, 0.02])
def test_accepted_move_frequency_matches_eq6(gap):
    temperature = 0.01
    space = _TwoStateSpace(gap)
    rng = np.random.default_rng(11)
    chains, steps = 2000, 30
    start = np.tile([0, 2, 3], (chains, 1))
    start[: chains // 2, 0] = 1
    u = rng.random((chains, steps, 3))
    trace = _Trace()
    ev = space.evaluate(0, start)
    hill_climb(space, 0, start, ev, u, temperature, trace)
    states = np.stack([start[:, 0]] + [n[:, 0] for n in trace.nodes], axis=1)
    proposed = np.minimum((u[:, :, 0] * 3).astype(int), 2) == 0  # finger 0 was drawn
    up = proposed & (states[:, :-1] == 0)
    down = proposed & (states[:, :-1] == 1)
    moved = states[:, 1:] != states[:, :-1]
    for mask, delta in ((up, gap), (down, -gap)):
        expected = 1.0 / (1.0 + np.exp(-delta / temperature))
        n = mask.sum()
        freq = moved[mask].mean()
        assert abs(freq - expected) < 4 * np.sqrt(expected * (1 - expected) / n) + 1e-9
    assert not moved[~proposed].any()  # fingers without neighbours never move


class _FullTrace:
    def __init__(self):
        self.rows = []

    def add(self, level, nodes, ev):
        self.rows.append((level, nodes.copy(), ev.theta.copy(), ev.q.copy(), ev.r.copy(),
                          ev.sample.copy()))


@pytest.mark.parametrize("temperature", [0.001, 0.05, 10.0])
@pytest.mark.parametrize("speculate", [1, 3, 8, 64])
def test_speculative_climb_is_the_step_by_step_chain(sphere, reach_set, hand, temperature,
                                                     speculate):
    # Cold chains reject most moves (the look-ahead serves many steps), hot ones accept most
    # (it is cut short every step): both must give the reference's states, trace and best.
    # Two fresh spaces: the reference must not read Θ the speculative climb cached.
    space, _ = _setup(sphere, reach_set, hand)
    ref_space, _ = _setup(sphere, reach_set, hand)
    rng = np.random.default_rng(5)
    level = 1
    n = space.levels[level].size
    start = np.stack([rng.choice(n, 3, replace=False) for _ in range(9)])
    u = rng.random((9, 40, 3))
    ev = space.evaluate(level, start)
    got_t, want_t = _FullTrace(), _FullTrace()
    got = hill_climb(space, level, start, ev, u, temperature, got_t, speculate=speculate)
    want = hill_climb_reference(ref_space, level, start, ev, u, temperature, want_t)
    np.testing.assert_array_equal(got[0], want[0])
    for name in ("theta", "q", "r", "sample"):
        np.testing.assert_array_equal(getattr(got[1], name), getattr(want[1], name))
    assert len(got_t.rows) == len(want_t.rows) == 40
    for a, b in zip(got_t.rows, want_t.rows, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    moved = sum((a[1] != b[1]).any() for a, b in zip(want_t.rows[1:], want_t.rows[:-1], strict=True))
    assert moved > 0  # the chains did move


class _BlockedSpace(_TwoStateSpace):
    """The two-state space with node 1 inadmissible (Θ = −inf)."""

    def evaluate(self, level, grasps):
        ev = super().evaluate(level, grasps)
        theta = np.where(grasps[:, 0] == 1, -np.inf, ev.theta)
        return Evaluation(theta, ev.q, ev.r, ev.sample)


@pytest.mark.parametrize("space", [_TwoStateSpace(0.01), _BlockedSpace(0.01)],
                         ids=["two-state", "inadmissible"])
def test_speculative_climb_without_moves_and_with_inadmissible_states(space):
    # Fingers 1 and 2 sit on nodes without neighbours (no proposal); on the blocked space every
    # move to node 1 is inadmissible, and chains that start there have Θ = −inf themselves.
    rng = np.random.default_rng(2)
    start = np.tile([0, 2, 3], (50, 1))
    start[::2, 0] = 1
    u = rng.random((50, 30, 3))
    ev = space.evaluate(0, start)
    got_t, want_t = _FullTrace(), _FullTrace()
    got = hill_climb(space, 0, start, ev, u, 0.01, got_t, speculate=8)
    want = hill_climb_reference(space, 0, start, ev, u, 0.01, want_t)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1].theta, want[1].theta)
    for a, b in zip(got_t.rows, want_t.rows, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


class _OrderCheck:
    """A final check that passes a hypothesis iff its F1 contact has a larger x than its F2
    contact, and (with ``thumb``) its F3 contact the smallest x of the three."""

    def __init__(self, thumb=False):
        self.thumb, self.calls = thumb, 0

    def batch(self, contacts, normals_out, q, r, sample):
        self.calls += 1
        x = np.asarray(contacts)[:, :, 0]
        ok = x[:, 0] > x[:, 1]
        if self.thumb:
            ok &= x[:, 2] < x[:, :2].min(1)
        return [("" if o else "fit", None) for o in ok]


def _failing_rounds(sphere, reach_set, hand, mode):
    """Six runs' rounds of two random candidates each, judged by an :class:`_OrderCheck`:
    ``(space, level 0, cands (6, 2, 3), their Evaluation, the check, its verdicts, passed)``."""
    space, _ = _setup(sphere, reach_set, hand)
    lv = space.levels[0]
    rng = np.random.default_rng(3)
    cands = np.stack([[rng.choice(lv.size, 3, replace=False) for _ in range(2)]
                      for _ in range(6)])  # (B=6, k=2, 3)
    ev = space.evaluate(0, cands.reshape(-1, 3))
    check = _OrderCheck(thumb=mode == "all")
    checked = check.batch(lv.positions[cands.reshape(-1, 3)], None, None, None, None)
    passed = np.array([r == "" for r, _ in checked]).reshape(6, 2)
    return space, lv, cands, ev, check, checked, passed


@pytest.mark.parametrize("mode", ["swap", "all"])
def test_a_failing_round_tries_other_finger_assignments(sphere, reach_set, hand, mode):
    from fgs.plan.rounds import ASSIGNMENT_STAGES, reassign

    space, lv, cands, ev, check, checked, passed = _failing_rounds(sphere, reach_set, hand, mode)
    got, ev2, checked2, passed2 = reassign(space, check, cands, ev, checked, passed,
                                           ASSIGNMENT_STAGES[mode])
    for b in range(6):
        if passed[b].any():  # a passing round is left as it was
            np.testing.assert_array_equal(got[b], cands[b])
            continue
        closing = ev.q.reshape(6, 2)[b] > 0
        # some assignment passes this check, but only contacts with force closure are retried
        assert passed2[b].any() == closing.any()
        if not closing.any():
            continue
        c = int(passed2[b].argmax())
        assert closing[c]
        assert sorted(got[b, c]) == sorted(cands[b, c])  # the same units, re-assigned
        if mode == "swap":
            np.testing.assert_array_equal(got[b, c], cands[b, c][[1, 0, 2]])
        row = b * 2 + c
        assert checked2[row][0] == ""
        want = space.evaluate(0, got[b, c][None])
        assert ev2.r[row] == want.r[0] and ev2.theta[row] == want.theta[0]
        np.testing.assert_allclose(ev2.q[row], ev.q[row], atol=1e-12)  # Q: a set function
    retried = ~passed.any(1) & (ev.q.reshape(6, 2) > 0).any(1)
    assert retried.any()  # the draw had failing rounds to retry


@pytest.mark.parametrize("mode", ["swap", "all"])
def test_the_tally_counts_every_assignment_the_check_judged(sphere, reach_set, hand, mode):
    from fgs.plan.checks import REASONS
    from fgs.plan.rounds import ASSIGNMENT_STAGES, reassign

    space, _ = _setup(sphere, reach_set, hand)
    lv = space.levels[0]
    # every run on units of its own, so a triple names its run; two runs whose result has force
    # closure offer it twice (as a run with fewer grasps does), so their assignments repeat
    triples = np.random.default_rng(3).permutation(lv.size)[:lv.size // 3 * 3].reshape(-1, 3)
    closes = space.evaluate(0, triples).q > 0
    assert closes.sum() >= 6 and len(triples) >= 12
    # each run's result closes, its second candidate is drawn from the rest
    cands = np.stack([triples[closes][:6], triples[~closes][:6] if (~closes).sum() >= 6
                      else triples[closes][6:12]], 1)
    cands[[1, 4], 1] = cands[[1, 4], 0]
    owner = np.full(lv.size, -1)
    for b in range(6):
        owner[cands[b].ravel()] = b

    class Judge:
        """Run 0 passes where F1's x exceeds F2's; everything else fails, as a fit in the odd
        runs and a collision in the even ones. Records (run, triple, verdict) of every ask."""

        asked: list = []

        def batch(self, contacts, *_):
            ids = [tuple(int(np.flatnonzero((lv.positions == p).all(1))[0]) for p in c)
                   for c in contacts]
            out = [("" if owner[t[0]] == 0 and c[0, 0] > c[1, 0] else
                    "fit" if owner[t[0]] % 2 else "collision", None)
                   for t, c in zip(ids, np.asarray(contacts), strict=True)]
            self.asked += [(int(owner[t[0]]), t, r) for t, (r, _) in zip(ids, out, strict=True)]
            return out

    check = Judge()
    ev = space.evaluate(0, cands.reshape(-1, 3))
    checked = check.batch(lv.positions[cands.reshape(-1, 3)])
    passed = np.array([r == "" for r, _ in checked]).reshape(6, 2)
    check.asked = []
    tally = np.zeros((6, len(REASONS)), np.int64)
    reassign(space, check, cands, ev, checked, passed, ASSIGNMENT_STAGES[mode], tally=tally)
    before = {(b, tuple(c)) for b in range(6) for c in cands[b].tolist()}
    want = np.zeros_like(tally)
    for b, t, r in dict.fromkeys(check.asked):  # each (run, triple) once, not judged before
        if (b, t) not in before:
            want[b, REASONS.index(r)] += 1
    np.testing.assert_array_equal(tally, want)
    closing = (ev.q.reshape(6, 2) > 0).any(1)
    # a run that passed, or had nothing with force closure to re-assign, was not checked again
    assert (tally.sum(1) > 0).tolist() == (~passed.any(1) & closing).tolist()
    # the repeating runs were asked the same assignments twice and counted them once
    assert len(check.asked) > want.sum() > 0
    assert len({x[2] for x in check.asked}) >= 2  # more than one column was filled


class _RecordingCheck(_OrderCheck):
    """Fails everything and records the contacts asked about."""

    def __init__(self):
        super().__init__()
        self.asked = []

    def batch(self, contacts, normals_out, q, r, sample):
        self.asked.append(np.asarray(contacts))
        return [("fit", None)] * len(contacts)


@pytest.mark.parametrize("limit", [1, 3, 8])
def test_the_thumb_moves_only_the_first_candidates(sphere, reach_set, hand, limit):
    from fgs.plan.rounds import ASSIGNMENT_STAGES, reassign

    space, _ = _setup(sphere, reach_set, hand)
    lv = space.levels[0]
    rng = np.random.default_rng(5)
    k = 6
    cands = np.stack([[rng.choice(lv.size, 3, replace=False) for _ in range(k)]
                      for _ in range(4)])  # (B=4, k=6, 3), every round failing
    ev = space.evaluate(0, cands.reshape(-1, 3))
    closing = ev.q.reshape(4, k) > 0
    assert closing.any()
    check = _RecordingCheck()
    reassign(space, check, cands, ev, [("fit", None)] * (4 * k), np.zeros((4, k), bool),
             ASSIGNMENT_STAGES["all"], limit)
    swap_rows = int(closing.sum())  # the swap asks every closing candidate once
    thumb_rows = 4 * int(closing[:, :min(limit, k)].sum())  # four thumb moves of the first ones
    assert sum(len(a) for a in check.asked) == swap_rows + thumb_rows


def test_the_searchs_assignment_only_skips_the_retry(sphere, reach_set, hand):
    from fgs.plan.rounds import ASSIGNMENT_STAGES, reassign

    space, _ = _setup(sphere, reach_set, hand)
    cands = np.array([[[0, 1, 2]]])
    check = _OrderCheck()
    ev = space.evaluate(0, cands.reshape(-1, 3))
    passed = np.zeros((1, 1), bool)
    out = reassign(space, check, cands, ev, [("fit", None)], passed,
                   ASSIGNMENT_STAGES["search"])
    assert check.calls == 0 and not out[3].any()


def test_acceptance_handles_inadmissible_proposals():
    pr = acceptance(np.array([0.1, -np.inf, -np.inf]), np.array([-np.inf, 0.0, -np.inf]), 0.01)
    np.testing.assert_allclose(pr, [0.0, 1.0, 0.5])


# --- the search on shapes -----------------------------------------------------------------------
def test_every_level_is_visited_in_order(sphere, reach_set, hand):
    cfg = PlanConfig(runs=3, maxiter=30, max_rounds=2)
    space, check = _setup(sphere, reach_set, hand, cfg)
    res = plan(space, check, cfg, seed=3)
    n_levels = space.n_levels
    assert n_levels == 4
    expected = np.repeat(np.arange(n_levels - 1, -1, -1), cfg.maxiter + 1)
    for run in res.runs:
        for rnd in range(len(run.rounds)):
            levels = run.trace_level[run.trace_round == rnd]
            np.testing.assert_array_equal(levels, expected)


def test_finds_force_closure_hypotheses_on_a_sphere(sphere, reach_set, hand):
    # A sphere is hard for this hand (a 14 cm one hits the palm, smaller ones are out of the
    # sampled manifold), so only the search is judged here: checks (b) and (c) are off.
    cfg = PlanConfig(runs=20, maxiter=30, max_rounds=15, residual_max=10.0,
                     collision_links="none")
    space, check = _setup(sphere, reach_set, hand, cfg)
    res = plan(space, check, cfg, seed=5)
    assert res.success_rate >= 0.95
    assert all(run.chosen.q > 0 for run in res.runs if run.success)


def test_finds_reachable_collision_free_force_closure_on_a_box(box, reach_set, hand):
    # All three checks on; the paper's maxiter. Most failed rounds end without force closure
    # (the top level settles on a well-reachable non-closing triple), so runs need ~3 rounds.
    cfg = PlanConfig(runs=20, maxiter=100)
    space, check = _setup(box, reach_set, hand, cfg)
    res = plan(space, check, cfg, seed=5)
    assert res.success_rate >= 0.95
    from fgs.hand.coupling import reachable_by_drive

    for run in res.runs:
        if run.success:
            chosen = run.chosen
            assert chosen.q > 0 and chosen.q_fit > 0
            assert len(set(chosen.units.tolist())) == 3
            # The fitted fingers touch the contacts: each recorded finger point, carried
            # through FK of the recorded posture, lies on its contact (plus the standoff) ...
            frames = chosen.palm2obj @ hand.fk(chosen.joints[None]).link_frames[0]
            for f, link in enumerate(hand.pad_links):
                p = frames[link, :3, :3] @ chosen.local_points[f] + frames[link, :3, 3]
                n = frames[link, :3, :3] @ chosen.local_normals[f]
                target = chosen.contacts[f] + cfg.fit_standoff * chosen.contact_normals[f]
                assert np.linalg.norm(p - target) <= cfg.fit_position_max + 1e-9
                assert np.degrees(np.arccos(min(-n @ chosen.contact_normals[f], 1.0))) <= \
                    cfg.fit_normal_max_deg + 1e-6
            # ... with a posture the drive can produce.
            assert reachable_by_drive(hand, chosen.joints[None], tol=1e-7)[0]


def test_determinism_and_independence_from_the_batch(sphere, reach_set, hand):
    cfg = PlanConfig(runs=4, maxiter=30, max_rounds=2)
    space, check = _setup(sphere, reach_set, hand, cfg)
    a = plan(space, check, cfg, seed=9)
    b = plan(space, check, cfg, seed=9)
    alone = plan(space, check, cfg, seed=9, runs=[2])
    for x, y in zip(a.runs, b.runs, strict=True):
        assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds]
        np.testing.assert_array_equal(x.trace_theta, y.trace_theta)
    np.testing.assert_array_equal(alone.runs[0].trace_theta, a.runs[2].trace_theta)
    assert [h.units.tolist() for h in alone.runs[0].rounds] == \
        [h.units.tolist() for h in a.runs[2].rounds]
    # plan.lockstep groups the runs (speed and memory only): groups of 1 and of 3 give the same
    for group in (1, 3):
        g = plan(space, check, dataclasses.replace(cfg, lockstep=group), seed=9)
        assert [r.run for r in g.runs] == [r.run for r in a.runs]
        for x, y in zip(a.runs, g.runs, strict=True):
            assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds]
            assert [h.reason for h in x.rounds] == [h.reason for h in y.rounds]
            np.testing.assert_array_equal(x.trace_theta, y.trace_theta)
            np.testing.assert_array_equal(x.rounds[-1].joints, y.rounds[-1].joints)
    c = plan(space, check, cfg, seed=10)
    assert any(not np.array_equal(x.trace_theta, y.trace_theta)
               for x, y in zip(a.runs, c.runs, strict=True))


def test_the_final_check_remembers_hypotheses_without_changing_them(sphere, reach_set, hand):
    """FinalCheck.batch checks a hypothesis once: a batch with repeats, in another order,
    after other batches, gives each row what a fresh check gives it alone."""
    cfg = PlanConfig(runs=4, maxiter=30, max_rounds=2)
    space, check = _setup(sphere, reach_set, hand, cfg)
    lv = space.levels[0]
    rng = np.random.default_rng(4)
    g = np.stack([rng.choice(lv.size, 3, replace=False) for _ in range(6)])
    ev = space.evaluate(0, g)
    rows = np.array([0, 1, 2, 1, 0, 3, 4, 5, 2])
    args = (lv.positions[g], lv.normals[g], ev.q, ev.r, ev.sample)
    first = check.batch(*(a[:3] for a in args))
    both = check.batch(*(a[rows] for a in args))
    assert check.memo_hits == 6  # rows 0-2 known from the first batch, 1, 0 and 2 repeated
    _, fresh_check = _setup(sphere, reach_set, hand, cfg)
    for k, i in enumerate(rows):
        alone = fresh_check.batch(*(a[i:i + 1] for a in args))[0]
        assert both[k][0] == alone[0]
        np.testing.assert_array_equal(both[k][1].joints, alone[1].joints)
        np.testing.assert_array_equal(both[k][1].palm2obj, alone[1].palm2obj)
    assert [x[0] for x in first] == [both[k][0] for k in range(3)]


def test_a_round_starts_from_the_best_of_its_start_samples(sphere, reach_set, hand):
    """start_samples S: the climb starts from the best (by Θ) of S random top-level triples,
    the first of which is the single start of S = 1; the steps are the same draws."""
    from fgs.plan.search import draw_round, run_round

    space, _ = _setup(sphere, reach_set, hand)
    top = space.start_level()
    one = draw_round(np.random.default_rng(5), space, "multilevel", 30, 512)
    many = draw_round(np.random.default_rng(5), space, "multilevel", 30, 512, start_samples=64)
    assert many.start.shape == (64, 3)
    np.testing.assert_array_equal(many.start[0], one.start)
    np.testing.assert_array_equal(many.steps, one.steps)
    assert all(len(set(t.tolist())) == 3 for t in many.start)
    theta = space.evaluate(top, many.start).theta
    batch = run_round(space, "multilevel", [many], 0.01)
    assert batch.trace_nodes[0, 0].tolist() == many.start[np.argmax(theta)].tolist()
    assert batch.trace_theta[0, 0] == pytest.approx(theta.max())
    assert theta.max() >= space.evaluate(top, one.start[None]).theta[0]


def test_a_reachable_start_is_the_first_the_hand_can_take(sphere, reach_set, hand):
    """start_reach τ: the climb starts from the first of the S draws that is admissible with a
    complete-code residual below τ (a uniform draw among such triples), else the first
    admissible one; Θ does not choose."""
    from fgs.plan.search import draw_round, run_round

    space, _ = _setup(sphere, reach_set, hand)
    top = space.start_level()
    lv = space.levels[top]
    many = draw_round(np.random.default_rng(5), space, "multilevel", 30, 512, start_samples=64)
    ok = np.isfinite(space.evaluate(top, many.start).theta)
    res = np.full(64, np.inf)
    res[ok] = space.reach_index.complete_residual(lv.positions[many.start[ok]],
                                                  lv.normals[many.start[ok]])
    tau = float(np.quantile(res[ok], 0.3))
    first = int(np.flatnonzero(ok & (res < tau))[0])
    batch = run_round(space, "multilevel", [many], 0.01, start_reach=tau)
    assert batch.trace_nodes[0, 0].tolist() == many.start[first].tolist()
    nowhere = run_round(space, "multilevel", [many], 0.01, start_reach=1e-12)
    assert nowhere.trace_nodes[0, 0].tolist() == many.start[int(np.flatnonzero(ok)[0])].tolist()
    again = run_round(space, "multilevel", [many], 0.01, start_reach=tau)
    np.testing.assert_array_equal(again.units, batch.units)
    # the space remembers the residuals it was asked (the same numbers), and the choice needs
    # no Θ of the starts it passes over: a fresh space evaluates only the chosen start on top
    np.testing.assert_array_equal(space.complete_residual(top, many.start[ok]), res[ok])
    fresh, _ = _setup(sphere, reach_set, hand)
    run_round(fresh, "multilevel", [many], 0.01, start_reach=tau)
    assert many.start[first].tolist() in [list(map(int, np.unravel_index(
        key, (fresh.levels[top].size,) * 3))) for key in fresh._cache[top]]
    assert len(fresh._cache[top]) < 64


def test_children_extension_takes_the_best_combination(sphere, reach_set, hand):
    from fgs.plan.search import extend_children

    space, _ = _setup(sphere, reach_set, hand)
    top = space.n_levels - 1
    grasp = np.array([[0, 7, 13]])
    best, ev = extend_children(space, top, grasp, np.zeros((1, 512, 3)))
    sets = space.levels[top].child_sets(grasp[0])
    mesh = np.stack([m.ravel() for m in np.meshgrid(*sets, indexing="ij")], axis=1)
    all_ev = space.evaluate(top - 1, mesh)
    assert ev.theta[0] == pytest.approx(all_ev.theta.max())
    assert set(best[0].tolist()) <= set(np.concatenate(sets).tolist())


def test_baselines_have_the_same_budget(sphere, reach_set, hand):
    space, check = _setup(sphere, reach_set, hand)
    cfg = PlanConfig(runs=2, maxiter=20, max_rounds=1)
    steps = space.n_levels * cfg.maxiter
    for method, length in (("flat", steps + 1), ("random", steps + 1),
                           ("multilevel", steps + space.n_levels)):
        res = plan(space, check, cfg, seed=1, method=method)
        assert res.method == method
        for run in res.runs:
            assert len(run.trace_theta) == length
            assert len(run.rounds) == 1
            if method != "multilevel":
                assert (run.trace_level == 0).all()


def test_exhausted_rounds_are_a_failed_run_not_an_error(sphere, reach_set, hand):
    for kw, reasons in (({"fit_position_max": 1e-9}, {"fit", "no_force_closure"}),
                        ({"final_check": "code", "residual_max": 1e-9},
                         {"residual", "no_force_closure"})):
        cfg = PlanConfig(runs=2, maxiter=5, max_rounds=3, **kw)
        space, check = _setup(sphere, reach_set, hand, cfg)
        res = plan(space, check, cfg, seed=2)
        assert res.success_rate == 0.0
        for run in res.runs:
            assert not run.success and len(run.rounds) == 3
            assert "3 rounds" in run.reason
            assert {h.reason for h in run.rounds} <= reasons


def _brute_closure(space) -> bool:
    """Reference: Q of every admissible ordered level-0 triple, one at a time."""
    from itertools import permutations

    lv = space.levels[0]
    tri = np.array(list(permutations(range(lv.size), 3)), dtype=np.int64)
    tri = tri[space.admissible(0, tri)]
    return any(lv.quality(t[None])[0] > 0 for t in tri)


def test_a_space_without_force_closure_fails_every_run_without_rounds(reach_set, hand, tmp_path):
    """A flat patch (every normal +z) has no force-closure triple: every run fails at once with
    that reason, no rounds, and the result still makes a plans artifact."""
    from itertools import combinations

    from fgs.artifacts import plans as artifact
    from fgs.provenance import Provenance

    g = np.linspace(-0.04, 0.04, 7)
    pts = np.array([[x, y, 0.0] for x in g for y in g])
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    tree = build_hierarchy(pts, nrm, pts.mean(0), 0.06, HierarchyConfig())
    space = make_space(tree, ReachIndex(reach_set), FAST, QualityConfig())
    assert space.levels[0].size <= space.ENUMERATE_UNITS
    exists, checked = space.closure_exists()
    assert not exists and not _brute_closure(space)
    triples = np.array(list(combinations(range(space.levels[0].size), 3)))
    assert checked == int(space.admissible(0, triples).sum())
    check = FinalCheck.from_config(reach_set, hand, pts, FAST, QualityConfig())
    res = plan(space, check, FAST, seed=1, runs=3)
    assert [r.success for r in res.runs] == [False] * 3
    for r in res.runs:
        assert r.rounds == () and len(r.trace_theta) == 0 and r.trace_contacts.shape == (0, 3, 3)
        assert r.reason.startswith("no force closure") and f"{checked} admissible" in r.reason
    path = artifact.write(tmp_path / "plans.h5", res, Provenance(stage="plan", config={},
                                                                   seed=1, inputs=()))
    back, _ = artifact.read(path)
    assert [r.reason for r in back.runs] == [r.reason for r in res.runs]


def test_a_small_space_with_force_closure_is_found_early(reach_set):
    """On a small sphere space the enumeration finds force closure, as the reference does, and
    stops before it has evaluated every triple."""
    from itertools import combinations

    mesh = trimesh.creation.icosphere(1, radius=0.05)
    pts, nrm = mesh.vertices, mesh.vertex_normals
    tree = build_hierarchy(pts, nrm, pts.mean(0), 0.05, HierarchyConfig())
    space = make_space(tree, ReachIndex(reach_set), FAST, QualityConfig())
    n = space.levels[0].size
    assert 3 <= n <= space.ENUMERATE_UNITS
    exists, checked = space.closure_exists(chunk=16)
    admissible = int(space.admissible(0, np.array(list(combinations(range(n), 3)))).sum())
    assert exists and _brute_closure(space)
    assert 0 < checked < admissible


def test_too_few_units_is_a_one_line_error(reach_set):
    pts = np.array([[0.0, 0, 0], [0.05, 0, 0]])
    nrm = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    tree = build_hierarchy(pts, nrm, pts.mean(0), 0.025, HierarchyConfig())
    with pytest.raises(NoResultError, match="at least 3"):
        make_space(tree, ReachIndex(reach_set), FAST, QualityConfig())


def _one_round(box, reach_set, hand, runs: int, seed0: int = 0):
    """``(space, check, batch)``: one multilevel round of ``runs`` runs on the box."""
    from fgs.plan.search import draw_round, run_round

    cfg = PlanConfig(runs=runs, maxiter=30, max_rounds=1)
    space, check = _setup(box, reach_set, hand, cfg)
    rngs = [np.random.default_rng(seed0 + i) for i in range(runs)]
    batch = run_round(space, "multilevel",
                      [draw_round(r, space, "multilevel", cfg.maxiter, cfg.children_cap)
                       for r in rngs], cfg.temperature)
    return space, check, batch


def test_round_candidates_start_with_the_paper_hypothesis(box, reach_set, hand):
    from fgs.plan.rounds import round_candidates

    space, _, batch = _one_round(box, reach_set, hand, 3)
    cands, ev = round_candidates(space, batch, 4)
    assert cands.shape == (3, 4, 3)
    np.testing.assert_array_equal(cands[:, 0], batch.units)
    np.testing.assert_allclose(ev.theta.reshape(3, 4)[:, 0], batch.final.theta)
    lvl0 = np.asarray(batch.trace_level) == 0
    for b in range(3):
        visited = {tuple(g) for g in batch.trace_nodes[b][lvl0]}
        assert {tuple(g) for g in cands[b]} <= visited | {tuple(batch.units[b])}


def test_round_neighbours_fill_the_free_places_with_one_contact_moved(box, reach_set, hand):
    from fgs.plan.rounds import NEIGHBOUR_PLACES, _moved, round_candidates

    space, _, batch = _one_round(box, reach_set, hand, 3)
    k = 24
    plain, _ = round_candidates(space, batch, k)
    cands, ev = round_candidates(space, batch, k, neighbours=True)
    short, _ = round_candidates(space, batch, NEIGHBOUR_PLACES, neighbours=True)
    lv = space.levels[0]
    lvl0 = np.asarray(batch.trace_level) == 0
    filled = 0
    for b in range(3):
        visited = {tuple(g) for g in batch.trace_nodes[b][lvl0]} | {tuple(batch.units[b])}
        rows = [tuple(g) for g in cands[b]]
        # the climb's own candidates come first, unchanged
        n_own = len({tuple(g) for g in plain[b]})
        assert rows[:n_own] == [tuple(g) for g in plain[b][:n_own]]
        new = [g for g in rows[n_own:] if g not in visited]
        assert len(set(new)) == len(new)  # no grasp twice
        # neighbours fill the first places only: a longer list starts as the short one
        assert all(j < NEIGHBOUR_PLACES for j, g in enumerate(rows) if g not in visited)
        assert rows[:NEIGHBOUR_PLACES] == [tuple(g) for g in short[b]]
        # ... and fill every one of those places that the climb and the neighbours can
        own = [np.array(g) for g in dict.fromkeys(rows[1:n_own]) if g != tuple(batch.units[b])]
        free = max(0, NEIGHBOUR_PLACES - 1 - len(own))
        can = len(_moved(space, batch.units[b], own, 10 ** 6))
        assert len(new) == min(free, can)
        theta = ev.theta.reshape(3, k)[b]
        q = ev.q.reshape(3, k)[b]
        for j, g in enumerate(rows[n_own:], start=n_own):
            if g in visited:
                continue
            filled += 1
            moved = [i for i in range(3) if g[i] != batch.units[b][i]]
            assert len(moved) == 1
            i = moved[0]
            u = int(batch.units[b][i])
            assert g[i] in lv.neighbours[lv.neighbours_indptr[u]:lv.neighbours_indptr[u + 1]]
            assert q[j] > 0 and np.isfinite(theta[j])
        th_new = [theta[j] for j, g in enumerate(rows) if j >= n_own and g not in visited]
        assert th_new == sorted(th_new, reverse=True)
    assert filled > 0


def _moves_reference(space, grasp, moves: int) -> set:
    """Scalar reference of ``fgs.plan.rounds._moves``: every grasp that puts exactly
    ``moves`` of the contacts of ``grasp`` on neighbouring units (loops over fingers and
    neighbours)."""
    lv = space.levels[0]
    nb = [lv.neighbours[lv.neighbours_indptr[u]:lv.neighbours_indptr[u + 1]].tolist()
          for u in grasp]
    out = set()
    for i in range(3):
        for a in nb[i]:
            g = list(grasp)
            g[i] = a
            if moves == 1:
                out.add(tuple(g))
                continue
            for j in range(i + 1, 3):
                for b in nb[j]:
                    h = list(g)
                    h[j] = b
                    out.add(tuple(h))
    return out


def test_moves_match_their_scalar_reference(box, reach_set, hand):
    from fgs.plan.rounds import TWO_MOVES_MAX, _moves

    space, _, batch = _one_round(box, reach_set, hand, 3)
    for grasp in batch.units:
        g = [int(x) for x in grasp]
        for moves in (1, 2):
            got = {tuple(int(x) for x in row) for row in _moves(space, grasp, moves)}
            ref = _moves_reference(space, g, moves)
            if moves == 2 and len(ref) > TWO_MOVES_MAX:
                assert len(got) == TWO_MOVES_MAX and got <= ref
            else:
                assert got == ref
            # a neighbour is never the node itself, so every move changes that many contacts
            assert all(sum(a != b for a, b in zip(r, g, strict=True)) == moves for r in got)


def test_neighbours_move_two_contacts_once_one_contact_moves_run_out(box, reach_set, hand):
    from fgs.plan.rounds import NEIGHBOUR_PLACES, _moved, round_candidates

    space, _, batch = _one_round(box, reach_set, hand, 3)
    n_two = 0
    for grasp in batch.units:
        g = tuple(int(x) for x in grasp)
        one = [tuple(int(x) for x in m) for m in _moved(space, grasp, [], 10 ** 6)]
        both = [tuple(int(x) for x in m) for m in _moved(space, grasp, [], 10 ** 6, contacts=2)]
        # every one-contact move first, as before; then the two-contact ones
        assert both[:len(one)] == one
        rest = both[len(one):]
        assert all(sum(a != c for a, c in zip(m, g, strict=True)) == 2 for m in rest)
        ev = space.evaluate(0, np.array(rest, np.int64).reshape(-1, 3))
        assert (ev.q > 0).all() and np.isfinite(ev.theta).all()
        assert list(ev.theta) == sorted(ev.theta, reverse=True)
        # ... all of those with force closure (the box's neighbourhoods are below the cap)
        ref = np.array(sorted(_moves_reference(space, list(g), 2)), np.int64)
        rev = space.evaluate(0, ref)
        closing = {tuple(r) for r in ref[(rev.q > 0) & np.isfinite(rev.theta)].tolist()}
        assert set(rest) == closing
        n_two += len(rest)
        # n caps the list, taken and skip are passed over
        assert [tuple(int(x) for x in m) for m in _moved(space, grasp, [], 3, contacts=2)] \
            == both[:3]
        if rest:
            skip = {rest[0]}
            again = [tuple(int(x) for x in m)
                     for m in _moved(space, grasp, [], 10 ** 6, skip, contacts=2)]
            assert again == [m for m in both if m != rest[0]]
    assert n_two > 0
    # in a round, two-contact moves only take places the one-contact ones leave free
    k = NEIGHBOUR_PLACES
    plain, _ = round_candidates(space, batch, k, neighbours=True)
    two, ev = round_candidates(space, batch, k, neighbours=True, contacts=2)
    for b in range(3):
        result = tuple(int(x) for x in batch.units[b])
        rows_one = [tuple(int(x) for x in g) for g in plain[b]]
        rows = [tuple(int(x) for x in g) for g in two[b]]
        filled = [g for g in rows_one[1:] if g != result]
        assert rows[1:1 + len(filled)] == filled
        # the places after the result hold grasps with force closure, or repeat the result
        q = ev.q.reshape(3, k)[b]
        assert all(q[j] > 0 for j, g in enumerate(rows) if j > 0 and g != result)


def test_plan_passes_neighbour_contacts_to_its_rounds(box, reach_set, hand, monkeypatch):
    import fgs.plan.core as core

    seen: list[int] = []
    real = core.round_candidates

    def spy(*args):
        seen.append(args[5])
        return real(*args)

    monkeypatch.setattr(core, "round_candidates", spy)
    for contacts in (1, 2):
        cfg = dataclasses.replace(FAST, runs=3, max_rounds=2, neighbour_contacts=contacts)
        space, check = _setup(box, reach_set, hand, cfg)
        first = plan(space, check, cfg, seed=5)
        again = plan(space, check, cfg, seed=5)  # deterministic with the option too
        assert [len(r.rounds) for r in first.runs] == [len(r.rounds) for r in again.runs]
        for a, b in zip(first.runs, again.runs, strict=True):
            for ha, hb in zip(a.rounds, b.rounds, strict=True):
                np.testing.assert_array_equal(ha.units, hb.units)
        assert seen and set(seen) == {contacts}
        seen.clear()


def test_round_candidates_pass_over_the_triples_a_run_refused(box, reach_set, hand):
    from fgs.plan.rounds import round_candidates

    space, _, batch = _one_round(box, reach_set, hand, 3)
    k = 12
    plain, _ = round_candidates(space, batch, k, neighbours=True)
    # refuse, per run, its second and third candidates and one moved grasp, and its result
    refused = [{tuple(g) for g in plain[b][[0, 1, 2, -1]].tolist()} for b in range(3)]
    refused[1] = None  # a run that has refused nothing
    cands, _ = round_candidates(space, batch, k, neighbours=True, refused=refused)
    for b in range(3):
        np.testing.assert_array_equal(cands[b, 0], batch.units[b])  # the round's result stays
        rows = [tuple(g) for g in cands[b, 1:].tolist()]
        if refused[b] is None:
            np.testing.assert_array_equal(cands[b], plain[b])
            continue
        free = [g for g in rows if g != tuple(batch.units[b].tolist())]
        assert not set(free) & refused[b]
        # the others keep their order: those of the plain list not refused come first
        kept = [g for g in (tuple(x) for x in plain[b, 1:].tolist()) if g not in refused[b]]
        assert free[:len(kept)] == kept[:len(free)]


def test_check_stages_start_small_and_double():
    from fgs.plan.rounds import stages

    assert stages(8) == [(0, 4), (4, 8)]  # the two halves of the default round
    assert stages(16) == [(0, 4), (4, 8), (8, 16)]
    assert stages(6) == [(0, 3), (3, 6)] and stages(4) == [(0, 2), (2, 4)]
    assert stages(1) == [(0, 1)] and stages(10) == [(0, 4), (4, 8), (8, 10)]
    assert stages(16, last=1) == [(0, 1)] and stages(16, last=6) == [(0, 4), (4, 6)]
    assert stages(3) == [(0, 2), (2, 3)] and stages(5) == [(0, 3), (3, 5)]
    assert stages(7) == [(0, 4), (4, 7)]
    for k in range(1, 9):  # up to eight: the two halves the check used before, empty ones left out
        half = (k + 1) // 2
        for last in [None, *range(k + 1)]:
            cut = k if last is None else last
            old = [(lo, hi) for lo, hi in ((0, min(half, cut)), (half, cut)) if lo < hi]
            assert stages(k, last) == old, (k, last)
    for k in range(1, 40):  # consecutive, covering every candidate once
        got = stages(k)
        assert got[0][0] == 0 and got[-1][1] == k
        assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(got, got[1:] + [(k, k + 1)], strict=True))


@pytest.mark.parametrize("k", [6, 12])
def test_staged_check_decides_as_checking_every_candidate(box, reach_set, hand, k):
    from fgs.plan.rounds import check_staged, round_candidates, stages

    space, check, batch = _one_round(box, reach_set, hand, 6, seed0=10)
    cands, ev = round_candidates(space, batch, k, neighbours=True)
    lv = space.levels[0]
    flat = cands.reshape(-1, 3)
    every = check.batch(lv.positions[flat], lv.normals[flat], ev.q, ev.r, ev.sample)
    every_passed = np.array([r == "" for r, _ in every]).reshape(6, k)
    staged, passed = check_staged(check, lv, cands, ev)
    # the same first passing candidate per run (or none), with the same check of it
    assert every_passed.any() and not every_passed.all()
    for b in range(6):
        assert passed[b].any() == every_passed[b].any()
        j = b * k + (int(every_passed[b].argmax()) if every_passed[b].any() else 0)
        assert staged[j] is not None and staged[j][0] == every[j][0]
        np.testing.assert_array_equal(staged[j][1].joints, every[j][1].joints)
        if not passed[b].any():  # a failing run was checked in full
            assert all(staged[b * k + c][0] == every[b * k + c][0] for c in range(k))
    # a run that passes in its first stage is checked no further; one that fails every
    # stage before the last reaches it (twelve: a third stage, 8-12)
    reached = [staged[b * k + k - 1] is not None for b in range(6)]
    assert reached == [not every_passed[b, :stages(k)[-1][0]].any() for b in range(6)]
    assert any(reached) and not all(reached)
    # the tally: per run, each distinct triple it had checked counted once, by its verdict;
    # in every run the second half repeats a candidate of the first
    from fgs.plan.checks import REASONS

    cands[:, 4] = cands[:, 1]
    ev = space.evaluate(0, cands.reshape(-1, 3))
    tally = np.zeros((6, len(REASONS)), np.int64)
    staged, _ = check_staged(check, lv, cands, ev, tally)
    flat = cands.reshape(-1, 3)
    for b in range(6):
        judged = {tuple(flat[b * k + c]): staged[b * k + c][0] for c in range(k)
                  if staged[b * k + c] is not None}
        want = [sum(v == reason for v in judged.values()) for reason in REASONS]
        assert tally[b].tolist() == want
    assert any(staged[b * k + 4] is not None for b in range(6))  # a repeat was reached


def test_plans_record_how_many_hypotheses_each_round_judged(box, reach_set, hand, tmp_path):
    """Every round records its final check's verdicts over all it tried (candidates and
    finger assignments); plans.h5 keeps them, and schema-3 files read as not recorded."""
    import h5py

    from fgs.artifacts import plans as artifact
    from fgs.plan.checks import REASONS
    from fgs.provenance import Provenance

    cfg = dataclasses.replace(PlanConfig(runs=12, maxiter=10, max_rounds=4), assignments="all",
                              round_candidates=2)
    space, check = _setup(box, reach_set, hand, cfg)
    res = plan(space, check, cfg, seed=3)
    hyps = [h for r in res.runs for h in r.rounds]
    assert hyps and any(h.passed for h in hyps) and any(not h.passed for h in hyps)
    for h in hyps:
        assert h.checked.shape == (len(REASONS),) and h.checked.sum() >= 1
        assert h.checked[REASONS.index(h.reason)] >= 1  # the recorded verdict is among them
        assert (h.checked[0] >= 1) == h.passed  # a failing round judged nothing passable
    path = artifact.write(tmp_path / "plans.h5", res, Provenance(stage="plan", config={},
                                                                   seed=3))
    back, _ = artifact.read(path, check_fresh=False)
    np.testing.assert_array_equal([h.checked for r in back.runs for h in r.rounds],
                                  [h.checked for h in hyps])
    totals = np.sum([h.checked for h in hyps], 0)
    got = artifact.summary(path)["hypotheses_checked"]
    assert got == {(r or "passed"): int(t) for r, t in zip(REASONS, totals, strict=True)}
    # a damaged record is refused in one line
    import shutil

    from fgs.errors import ArtifactError

    def damaged(edit, match):
        bad = tmp_path / f"bad-{match[:8]}.h5"
        shutil.copy(path, bad)
        with h5py.File(bad, "r+") as f:
            edit(f["rounds/checked"])
        with pytest.raises(ArtifactError, match=match):
            artifact.read(bad, check_fresh=False)

    def twice(ds):
        ds.attrs["columns"] = ["", "fit", *REASONS[2:]]  # 'fit' twice, no no_force_closure

    def negative(ds):
        ds[0, 3] = -5

    def mixed(ds):
        ds[0, 0] = -1

    damaged(twice, "each of")
    damaged(negative, "counts")
    damaged(mixed, "mixes")
    damaged(lambda ds: ds.attrs.__delitem__("columns"), "no attribute 'columns'")
    with h5py.File(path, "r+") as f:  # a schema-3 file: not recorded
        del f["rounds/checked"]
        f.attrs["schema_version"] = 3
    old, _ = artifact.read(path, check_fresh=False)
    assert all((h.checked == -1).all() for r in old.runs for h in r.rounds)
    assert "hypotheses_checked" not in artifact.summary(path)


def test_closure_first_ranks_every_force_closure_grasp_above_the_rest(sphere, reach_set, hand):
    tree, _ = sphere
    paper = make_space(tree, ReachIndex(reach_set),
                       dataclasses.replace(FAST, closure_first=False), QualityConfig())
    first = make_space(tree, ReachIndex(reach_set),
                       dataclasses.replace(FAST, closure_first=True), QualityConfig())
    rng = np.random.default_rng(5)
    n = tree.levels[0].positions.shape[0]
    g = np.array([rng.choice(n, 3, replace=False) for _ in range(400)])
    a, b = paper.evaluate(0, g), first.evaluate(0, g)
    fc, ok = a.q > 0, np.isfinite(a.theta)
    assert fc.any() and (ok & ~fc).any()
    np.testing.assert_allclose(b.theta[fc], a.theta[fc])
    np.testing.assert_allclose(b.theta[ok & ~fc], a.theta[ok & ~fc] - 1.0)
    assert b.theta[ok & ~fc].max() < b.theta[fc].min()
    np.testing.assert_array_equal(b.q, a.q)
    assert (b.theta[~ok] == a.theta[~ok]).all()  # inadmissible stays inadmissible
    # a depth scan's estimated normals: the paper's Theta even with closure_first
    scan = make_space(tree, ReachIndex(reach_set),
                      dataclasses.replace(FAST, closure_first=True), QualityConfig(), scan=True)
    np.testing.assert_array_equal(scan.evaluate(0, g).theta, a.theta)


def test_check_c_measures_non_distal_links_to_the_surface_when_asked(reach_set, hand, box):
    from fgs.plan.distance_grid import cloud_spacing

    _, pts = box
    # the box's outward normals: along the axis whose face the point lies on
    half = np.array([0.035, 0.035, 0.0975])
    k = np.argmax(np.abs(pts) / half, axis=1)
    normals = np.zeros_like(pts)
    normals[np.arange(len(pts)), k] = np.sign(pts[np.arange(len(pts)), k])
    on = FinalCheck.from_config(reach_set, hand, pts, PlanConfig(), QualityConfig(), normals=normals)
    assert on.clearance.patch == pytest.approx(cloud_spacing(pts)) and on.clearance.patch > 0
    # the distal links (the pads) are left to the points; every other checked link is not
    pads = set(hand.pad_links)
    assert not set(on._surface_links.tolist()) & pads
    assert set(on._surface_links.tolist()) | pads >= set(on.checked.tolist())
    off = FinalCheck.from_config(reach_set, hand, pts, PlanConfig(clearance_surface=False),
                                 QualityConfig(), normals=normals)
    assert off.clearance.patch == 0.0
    no_normals = FinalCheck.from_config(reach_set, hand, pts, PlanConfig(), QualityConfig())
    assert no_normals.clearance.patch == 0.0


def _box_normals(pts):
    half = np.array([0.035, 0.035, 0.0975])
    k = np.argmax(np.abs(pts) / half, axis=1)
    normals = np.zeros_like(pts)
    normals[np.arange(len(pts)), k] = np.sign(pts[np.arange(len(pts)), k])
    return normals


def test_touch_quality_judges_q_where_the_pads_will_touch(reach_set, hand, box):
    """plan.touch_quality: a grasp that passes is rejected once the surface where its pads will
    touch (the cloud points nearest each distal link) faces another way, within the 60° of the
    angle rule; without the rule it still passes."""
    tree, pts = box
    normals = _box_normals(pts)
    cfg = PlanConfig(runs=4, maxiter=100)
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    base = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig(), normals=normals)
    res = plan(space, base, cfg, seed=5)
    h = next(run.chosen for run in res.runs if run.success)
    args = (h.contacts[None], h.contact_normals[None], np.array([h.q]), np.array([h.r]),
            np.array([h.sample]))
    assert base.batch(*args)[0][0] == ""
    frames = base._link2obj(h.palm2obj[None], h.joints[None])
    tp, _ = base.clearance.touch_points(frames, hand.pad_links, base.touch_distance,
                                        h.contact_normals[None])
    # Turn the surface under every pad by 50° towards the grasp's centre: each contact then
    # pushes the object sideways away from the others (outside the friction cones).
    centre = h.contacts.mean(0)
    turned = normals.copy()
    for f in range(3):
        near = np.linalg.norm(pts - tp[0, f], axis=1) < 0.004
        n = h.contact_normals[f]
        side = (centre - h.contacts[f]) - ((centre - h.contacts[f]) @ n) * n
        side /= np.linalg.norm(side)
        turned[near] = np.cos(np.radians(50)) * n + np.sin(np.radians(50)) * side
    with_rule = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig(),
                                       normals=turned)
    without = FinalCheck.from_config(reach_set, hand, pts,
                                     dataclasses.replace(cfg, touch_quality=False),
                                     QualityConfig(), normals=turned)
    reason, al = without.batch(*args)[0]
    assert reason == ""
    # the posture that passes without the rule is not in force closure where its pads touch
    # (and was on the unturned surface); with the rule no seed passes
    frames = without._link2obj(al.palm2obj[None], al.joints[None])
    pads = frames[0, list(hand.pad_links)]
    points = (np.einsum("fij,fj->fi", pads[:, :3, :3], al.local_points) + pads[:, :3, 3])[None]
    for chk, closes in ((with_rule, False), (base, True)):
        ang, tp, tn = chk.clearance.touch(frames, hand.pad_links, chk.touch_distance,
                                          h.contact_normals[None])
        # one pass gives what the two separate queries give
        np.testing.assert_array_equal(ang, chk.clearance.touch_angle(
            frames, hand.pad_links, h.contact_normals[None], chk.touch_distance))
        want = chk.clearance.touch_points(frames, hand.pad_links, chk.touch_distance,
                                          h.contact_normals[None])
        np.testing.assert_array_equal(tp, want[0])
        np.testing.assert_array_equal(tn, want[1])
        assert (chk._touch_q(points, h.contact_normals[None], tp, tn)[0] > 0) == closes
    assert with_rule.batch(*args)[0][0] != ""


@pytest.mark.parametrize("clearance", [0.001, -0.002])
def test_check_c_finds_deep_postures_as_the_exact_clearance_does(reach_set, hand, box, clearance):
    """The counting shortcut of check (c) (a point deep inside a link) rejects exactly the
    postures the exact clearance rejects, also when a noise allowance makes the links'
    clearance negative (a point may then lie inside a link by less than it)."""
    _, pts = box
    check = FinalCheck.from_config(reach_set, hand, pts,
                                   PlanConfig(link_clearance=clearance, clearance_surface=False),
                                   QualityConfig())
    rng = np.random.default_rng(3)
    s = rng.choice(reach_set.n_samples, 400, replace=False)
    # reach samples' postures with their palms placed round the box, pads near its faces
    palm = np.tile(np.eye(4), (len(s), 1, 1))
    palm[:, :3, 3] = rng.uniform(-0.09, 0.09, (len(s), 3)) * [1.0, 1.0, 1.6]
    frames = check._link2obj(palm, reach_set.joints[s])
    _, link = check._violation(frames)
    _, exact = check._exact_violation(frames)
    assert 0 < (exact >= 0).sum() < len(s)  # both outcomes occur
    np.testing.assert_array_equal(link >= 0, exact >= 0)


def test_normal_margin_narrows_the_cones_of_check_a(reach_set, hand, box):
    """plan.normal_margin_deg: fit mode's check (a) needs Q > 0 at the fitted contacts with the
    cones narrowed by the margin. A margin of the cone's whole half-angle leaves frictionless
    contacts, which three never hold in force closure; 0 is the check without it."""
    tree, pts = box
    normals = _box_normals(pts)
    cfg = PlanConfig(runs=4, maxiter=100, normal_margin_deg=0.0)
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    base = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig(), normals=normals)
    assert base.normal_margin == 0.0 and base.mu_margin == pytest.approx(0.5)
    h = next(run.chosen for run in plan(space, base, cfg, seed=5).runs if run.success)
    args = (h.contacts[None], h.contact_normals[None], np.array([h.q]), np.array([h.r]),
            np.array([h.sample]))
    assert base.batch(*args)[0][0] == ""
    whole = dataclasses.replace(cfg, normal_margin_deg=float(np.degrees(np.arctan(0.5))) + 1.0)
    chk = FinalCheck.from_config(reach_set, hand, pts, whole, QualityConfig(), normals=normals)
    assert chk.mu_margin == 0.0
    assert chk.batch(*args)[0][0] == "no_force_closure"


def test_q_min_is_a_margin_of_force_closure_at_the_fitted_posture(reach_set, hand, box):
    """plan.q_min: a hypothesis whose Q at the fitted contacts lies below the margin fails (a)
    as no_force_closure, however the rest of the check goes; at the margin it passes."""
    tree, pts = box
    normals = _box_normals(pts)
    cfg = PlanConfig(runs=4, maxiter=100, q_min=0.0)
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    base = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig(), normals=normals)
    h = next(run.chosen for run in plan(space, base, cfg, seed=5).runs if run.success)
    args = (h.contacts[None], h.contact_normals[None], np.array([h.q]), np.array([h.r]),
            np.array([h.sample]))
    reason, al = base.batch(*args)[0]
    assert reason == "" and al.q_fit > 0
    for margin, want in ((0.5 * al.q_fit, ""), (2.0 * al.q_fit, "no_force_closure")):
        chk = FinalCheck.from_config(reach_set, hand, pts, dataclasses.replace(cfg, q_min=margin),
                                     QualityConfig(), normals=normals)
        assert chk.q_min == margin
        got, other = chk.batch(*args)[0]
        assert got == want
        # the margin may pick another of the fit's seeds, never one below it
        assert (other.q_fit >= margin) == (want == "")
