"""The normal turn of a cloud near its units (fgs.plan.checks.normal_turn) and the per-space
normal margin it gives check (a) (plan.normal_margin_radius, docs/fit.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck, normal_turn
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def _turn_of(cloud, cloud_normals, units, unit_normals, radius):
    return normal_turn(units, unit_normals, cKDTree(cloud), cloud_normals, radius)


def _turn_reference(cloud, cloud_normals, units, unit_normals, radius):
    """normal_turn one unit and one cloud point at a time."""
    out = []
    for p, n in zip(units, unit_normals, strict=True):
        near = np.linalg.norm(cloud - p, axis=1) <= radius
        c = cloud_normals[near] @ n
        c = c[c > 0]
        out.append(float(np.arccos(min(1.0, c.min()))) if c.size else 0.0)
    return np.array(out)


def test_normal_turn_equals_its_scalar_reference():
    rng = np.random.default_rng(4)
    cloud = rng.uniform(-0.02, 0.02, (3000, 3))
    normals = rng.normal(size=(3000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    units = np.vstack([rng.uniform(-0.02, 0.02, (40, 3)), [[1.0, 1.0, 1.0]]])  # one far away
    unit_normals = rng.normal(size=(41, 3))
    unit_normals /= np.linalg.norm(unit_normals, axis=1, keepdims=True)
    got = _turn_of(cloud, normals, units, unit_normals, 0.004)
    np.testing.assert_allclose(got, _turn_reference(cloud, normals, units, unit_normals, 0.004),
                               atol=1e-12)
    assert got[-1] == 0.0 and (got[:-1] > 0).all()


def test_a_plane_does_not_turn():
    g = np.stack(np.meshgrid(np.arange(-20, 21), np.arange(-20, 21)), -1).reshape(-1, 2) * 1e-3
    cloud = np.column_stack([g, np.zeros(len(g))])
    up = np.tile([0.0, 0.0, 1.0], (len(cloud), 1))
    units = cloud[::97]
    np.testing.assert_array_equal(_turn_of(cloud, up, units, up[::97], 0.004), 0.0)


def test_a_sphere_turns_by_the_angle_its_chord_subtends():
    radius, rho = 0.05, 0.004
    n = _fibonacci(20_000)
    units = _fibonacci(50)
    turn = _turn_of(radius * n, n, radius * units, units, rho)
    bound = 2 * np.arcsin(rho / (2 * radius))  # the widest angle within a chord of rho
    assert (turn <= bound + 1e-9).all()
    assert (turn >= 0.8 * bound).all()  # the lattice (~1.3 mm) comes near the bound


def test_a_thin_plate_leaves_out_its_far_side_and_lonely_units_are_zero():
    g = np.stack(np.meshgrid(np.arange(-10, 11), np.arange(-10, 11)), -1).reshape(-1, 2) * 1e-3
    top = np.column_stack([g, np.full(len(g), 0.001)])
    bottom = np.column_stack([g, np.full(len(g), -0.001)])
    cloud = np.vstack([top, bottom])
    normals = np.vstack([np.tile([0.0, 0.0, 1.0], (len(g), 1)), np.tile([0.0, 0.0, -1.0], (len(g), 1))])
    units = top[[0, 220]]
    assert np.array_equal(_turn_of(cloud, normals, units, normals[[0, 220]], 0.004), [0.0, 0.0])
    far = np.array([[1.0, 1.0, 1.0]])
    assert _turn_of(cloud, normals, far, np.array([[0.0, 0.0, 1.0]]), 0.004)[0] == 0.0


@pytest.fixture(scope="module")
def ball():
    """A 40-unit ball of 70 mm radius and its dense cloud with normals."""
    radius = 0.07
    nrm = _fibonacci(40)
    tree = build_hierarchy(radius * nrm, nrm, np.zeros(3), radius, HierarchyConfig())
    dense = _fibonacci(12_000)
    return tree, radius * dense, dense


def test_a_space_margin_is_the_median_turn_of_its_units_at_most_the_cap(ball, reach_set, hand):
    """plan.normal_margin_radius > 0: a space is planned exactly as with the fixed margin set
    to its units' median normal turn (capped by normal_margin_deg)."""
    tree, cloud, normals = ball
    cfg = PlanConfig(runs=3, maxiter=30, max_rounds=4, normal_margin_radius=0.004)
    lv = tree.levels[0]
    turn = np.degrees(np.median(_turn_of(cloud, normals, lv.positions, lv.normals, 0.004)))
    assert 2.0 < turn < 10.0  # chord 4 mm on a 70 mm ball: at most 3.3 deg

    def run(c):
        space = make_space(tree, ReachIndex(reach_set), c, QualityConfig())
        check = FinalCheck.from_config(reach_set, hand, cloud, c, QualityConfig(), normals=normals)
        return plan(space, check, c, seed=2)

    per_space = run(cfg)
    fixed = run(dataclasses.replace(cfg, normal_margin_radius=0.0, normal_margin_deg=float(turn)))
    assert any(r.success for r in per_space.runs)
    for x, y in zip(per_space.runs, fixed.runs, strict=True):
        assert [(h.units.tolist(), h.reason) for h in x.rounds] == \
            [(h.units.tolist(), h.reason) for h in y.rounds]
    capped = run(dataclasses.replace(cfg, normal_margin_deg=1.0))
    at_cap = run(dataclasses.replace(cfg, normal_margin_deg=1.0, normal_margin_radius=0.0))
    for x, y in zip(capped.runs, at_cap.runs, strict=True):
        assert [h.reason for h in x.rounds] == [h.reason for h in y.rounds]


def test_with_margin_copies_and_keeps_the_original(reach_set, hand, ball):
    _, cloud, normals = ball
    check = FinalCheck.from_config(reach_set, hand, cloud, PlanConfig(), QualityConfig(),
                                   normals=normals)
    other = check.with_margin(np.radians(4.0))
    assert other is not check and check.normal_margin == pytest.approx(np.radians(10.0))
    assert other.mu_margin == pytest.approx(np.tan(np.arctan(0.5) - np.radians(4.0)))
    assert other.with_margin(np.radians(4.0)) is other and other._memo is not check._memo
