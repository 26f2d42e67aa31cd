"""Rounds on a small space (fgs.plan.enumerate): every ordered triple evaluated once, a round's
hypotheses drawn from the force-closure ones by Gumbel-top-k, deterministic per run."""

from __future__ import annotations

import dataclasses
from itertools import permutations

import numpy as np
import pytest

from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.plan.enumerate import EnumeratedSpace, enumerated, triple_count
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex

CFG = PlanConfig(runs=6, maxiter=30, max_rounds=4, enumerate_max=40_000)


@pytest.mark.parametrize("n", [3, 4, 7])
def test_triple_count_counts_the_permutations(n):
    assert triple_count(n) == len(list(permutations(range(n), 3)))


def test_draw_is_without_replacement_in_proportion_to_exp_theta():
    theta = np.array([0.0, -0.01, -0.02, -0.05, -0.5])
    space = EnumeratedSpace(triples=np.arange(15).reshape(5, 3), theta=theta)
    rng = np.random.default_rng(3)
    t = 0.01
    first = np.array([space.draw(rng, 1, t)[0] for _ in range(20_000)])
    p = np.exp(theta / t) / np.exp(theta / t).sum()
    freq = np.bincount(first, minlength=5) / len(first)
    assert np.all(np.abs(freq - p) <= 4 * np.sqrt(p * (1 - p) / len(first)) + 1e-12)
    for _ in range(50):
        three = space.draw(rng, 3, t)
        assert len(set(three.tolist())) == 3
    # fewer triples than places: all of them, then the first again
    many = space.draw(rng, 8, t)
    assert sorted(set(many.tolist())) == list(range(5)) and (many[5:] == many[0]).all()
    # a draw depends on its generator only
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    assert space.draw(a, 3, t).tolist() == space.draw(b, 3, t).tolist()


def _ball(n=30, radius=0.07):
    """Units on a sphere: n points of a Fibonacci lattice with outward normals."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    nrm = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
    pts = radius * nrm
    return build_hierarchy(pts, nrm, pts.mean(0), radius, HierarchyConfig()), pts


@pytest.fixture(scope="module")
def ball():
    return _ball()


def _setup(ball, reach_set, hand, cfg):
    tree, pts = ball
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    check = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig())
    return space, check


def test_a_small_space_draws_its_rounds_from_every_triple(ball, reach_set, hand):
    space, check = _setup(ball, reach_set, hand, CFG)
    n = space.levels[0].size
    assert n == 30 and enumerated(space, CFG.enumerate_max, "multilevel")
    assert not enumerated(space, CFG.enumerate_max, "flat")
    assert not enumerated(space, 0, "multilevel") and not enumerated(space, n ** 3 // 2, "multilevel")
    res = plan(space, check, CFG, seed=4)
    k = CFG.round_candidates
    for run in res.runs:
        assert run.rounds
        # one round's trace is its k candidates on level 0
        assert len(run.trace_theta) == k * len(run.rounds) and (run.trace_level == 0).all()
        for h in run.rounds:
            assert h.q > 0 and len(set(h.units.tolist())) == 3
    # the triples drawn from: every admissible ordered triple with force closure, with its Θ
    whole = EnumeratedSpace.of(space)
    every = np.array(list(permutations(range(n), 3)), np.int64)
    fc = space.evaluate(0, every)
    keep = np.isfinite(fc.theta) & (fc.q > 0)
    np.testing.assert_array_equal(whole.triples, every[keep])
    np.testing.assert_allclose(whole.theta, fc.theta[keep], rtol=0, atol=1e-12)


def test_small_space_rounds_are_deterministic_and_independent_of_the_batch(ball, reach_set, hand):
    space, check = _setup(ball, reach_set, hand, CFG)
    a = plan(space, check, CFG, seed=9)
    b = plan(space, check, CFG, seed=9)
    for group in (1, 4):
        g = plan(space, check, dataclasses.replace(CFG, lockstep=group), seed=9)
        for x, y, z in zip(a.runs, b.runs, g.runs, strict=True):
            assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds] \
                == [h.units.tolist() for h in z.rounds]
            np.testing.assert_array_equal(x.trace_theta, z.trace_theta)
    c = plan(space, check, CFG, seed=10)
    assert any([h.units.tolist() for h in x.rounds] != [h.units.tolist() for h in y.rounds]
               for x, y in zip(a.runs, c.runs, strict=True))


def test_enumerate_max_zero_climbs_as_the_paper(ball, reach_set, hand):
    cfg = dataclasses.replace(CFG, enumerate_max=0, runs=2)
    space, check = _setup(ball, reach_set, hand, cfg)
    res = plan(space, check, cfg, seed=4)
    # a climb's trace holds its steps on every level, far more than a round's candidates
    assert all(len(r.trace_theta) > cfg.round_candidates * len(r.rounds) for r in res.runs)
    assert len(space._cache[0]) < triple_count(space.levels[0].size)
