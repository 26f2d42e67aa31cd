"""The deep-seed flag (fgs.plan.seed_flag): the compiled loop against its numpy reference, the
rotation against fit_rigid's, known answers (a hand posed in a cloud, a cloud far away), and
Θ's penalty in the search space."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgs.geometry.transforms import fit_rigid, random_rotation, rigid_correlation
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.plan.distance_grid import DistanceGrid
from fgs.plan.seed_flag import SeedFlag, deep_spheres, sphere_sets
from fgs.plan.seed_flag_kernel import _REST, _rotation, _svd_rotation
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex

FAST = PlanConfig(runs=6, maxiter=30, max_rounds=10)


def _box_cloud(n=4000, extents=(0.07, 0.07, 0.195)):
    mesh = trimesh.creation.box(extents=extents)
    pts, faces = trimesh.sample.sample_surface_even(mesh, n, seed=1)
    return pts, mesh.face_normals[faces]


@pytest.fixture(scope="module")
def box_check(hand, reach_set):
    pts, normals = _box_cloud()
    return FinalCheck.from_config(reach_set, hand, pts, PlanConfig(), QualityConfig(),
                                  index=ReachIndex(reach_set), normals=normals), pts, normals


# --- the rotation ---------------------------------------------------------------------------
def test_rotation_matches_fit_rigid():
    rng = np.random.default_rng(3)
    for _ in range(200):
        src = rng.normal(size=(3, 3)) * 0.05
        rot = random_rotation(rng)
        dst = src @ rot.T + rng.normal(size=3) + rng.normal(size=(3, 3)) * 0.005
        ns = rng.normal(size=(3, 3))
        ns /= np.linalg.norm(ns, axis=1, keepdims=True)
        nd = ns @ rot.T
        h, _, _ = rigid_correlation(src, dst, ns, nd)
        r = np.empty((3, 3))
        assert _rotation(np.ascontiguousarray(h), r, _REST)
        want = fit_rigid(src, dst, ns, nd)[:3, :3]
        np.testing.assert_allclose(r, want, atol=1e-9)


def test_rotation_falls_back_where_it_is_not_unique():
    # collinear points without normals: the rotation about their line is free
    src = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]])
    h, _, _ = rigid_correlation(src, src)
    r = np.empty((3, 3))
    assert not _rotation(np.ascontiguousarray(h), r, _REST)
    _svd_rotation(np.ascontiguousarray(h), r)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(src @ r.T, src, atol=1e-12)  # it maps the line onto itself


# --- the spheres and the grid ---------------------------------------------------------------
def test_sphere_sets_largest_first_and_in_the_links(hand):
    links = [i for i in range(hand.n_links) if i not in hand.pad_links]
    used, slot, centres, radii = sphere_sets(hand, links, np.zeros(len(links)))
    assert list(used) == sorted(links)
    assert len(slot) == len(centres) == len(radii) > 0
    assert np.all(np.diff(radii) <= 0)
    # a core sphere lies inside its link: its centre is deeper in the link than its radius
    frames = hand.fk(np.zeros((1, 8))).link_frames[0]
    for s in range(0, len(radii), 7):
        li = used[slot[s]]
        p = frames[li, :3, :3] @ centres[s] + frames[li, :3, 3]
        d = hand.signed_distance(p[None], frames)[li, 0]
        assert d <= -radii[s] + 1e-9


def test_deep_spheres_known_answers():
    cloud = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    grid = DistanceGrid(cloud, margin=0.03, h_min=0.001, voxels=10**6)
    q = np.array([[0.0, 0.0, 0.0], [0.0, 0.02, 0.0], [0.5, 0.5, 0.5]])
    got = deep_spheres(grid, q, np.array([0.01, 0.01, 1.0]))
    # on a point; 20 mm from any point with r = 10 mm; outside the grid
    assert got.tolist() == [True, False, False]


# --- the flag -------------------------------------------------------------------------------
def test_kernel_matches_reference(box_check, reach_set):
    check, pts, normals = box_check
    flag = check.seed_flag(8)
    rng = np.random.default_rng(5)
    idx = rng.integers(0, len(pts), size=(150, 3))
    c, m = pts[idx], normals[idx]
    fast, ref = flag(c, m), flag.reference(c, m)
    assert fast.tolist() == ref.tolist()
    assert 0 < fast.sum() < len(fast)  # both answers occur on this batch
    assert flag.asked == 150 and flag.flagged == int(fast.sum())


def test_flag_is_deterministic_and_per_set(box_check):
    check, pts, normals = box_check
    flag = check.seed_flag(8)
    rng = np.random.default_rng(6)
    idx = rng.integers(0, len(pts), size=(60, 3))
    c, m = pts[idx], normals[idx]
    first = flag(c, m)
    order = rng.permutation(60)
    assert flag(c[order], m[order]).tolist() == first[order].tolist()
    assert [bool(flag(c[i:i + 1], m[i:i + 1])[0]) for i in range(60)] == first.tolist()


def test_a_sample_posed_in_the_cloud_is_flagged(hand, reach_set):
    index = ReachIndex(reach_set)
    s = 123
    frames = hand.fk(reach_set.joints[s:s + 1]).link_frames[0]
    links = [i for i in range(hand.n_links) if i not in hand.pad_links]
    used, slot, centres, radii = sphere_sets(hand, links, np.zeros(len(links)))
    # a cloud at the palm's largest core sphere, the hand where sample s puts it (palm frame)
    li = used[slot[0]]
    core = frames[li, :3, :3] @ centres[0] + frames[li, :3, 3]
    blob = core + np.random.default_rng(0).normal(size=(200, 3)) * 0.002
    contacts, normals_out = reach_set.pad_centres[s:s + 1], -reach_set.pad_normals[s:s + 1]
    assert index.nearest(contacts, normals_out, 1)[0, 0] == s
    deep = SeedFlag(reach_set, index, hand, links, np.zeros(len(links)),
                    DistanceGrid(blob, 0.05), seeds=1)
    assert deep(contacts, normals_out).tolist() == [True]
    far = SeedFlag(reach_set, index, hand, links, np.zeros(len(links)),
                   DistanceGrid(blob + 1.0, 0.05), seeds=1)
    assert far(contacts, normals_out).tolist() == [False]
    # the same posture moved rigidly with its contacts stays flagged
    rot, shift = random_rotation(np.random.default_rng(2)), np.array([0.3, -0.2, 0.1])
    moved = SeedFlag(reach_set, index, hand, links, np.zeros(len(links)),
                     DistanceGrid(blob @ rot.T + shift, 0.05), seeds=1)
    assert moved(contacts @ rot.T + shift, normals_out @ rot.T).tolist() == [True]


def test_no_links_no_flag(hand, reach_set):
    pts, normals = _box_cloud(500)
    code = FinalCheck.from_config(reach_set, hand, pts, PlanConfig(final_check="code"),
                                  QualityConfig(), index=ReachIndex(reach_set))
    assert code.seed_flag(16) is None
    none = FinalCheck.from_config(reach_set, hand, pts, PlanConfig(collision_links="none"),
                                  QualityConfig(), index=ReachIndex(reach_set))
    assert none.seed_flag(16) is None


# --- Θ -------------------------------------------------------------------------------------
class _Always:
    def __call__(self, positions, normals_out, near=None):
        self.seen = getattr(self, "seen", 0) + len(positions)
        return np.ones(len(positions), bool)


def _space(reach_set, cfg, check=None, index=None):
    pts, normals = _box_cloud(3000)
    c = pts.mean(0)
    tree = build_hierarchy(pts[::10], normals[::10], c, float(np.linalg.norm(pts - c, axis=1).max()),
                           HierarchyConfig())
    return make_space(tree, index or ReachIndex(reach_set), cfg, QualityConfig(), check=check)


def test_penalty_lowers_theta_of_closing_grasps_only(reach_set):
    plain = _space(reach_set, FAST)
    assert plain.seed_flag is None
    flagged = _space(reach_set, FAST)
    flagged.seed_flag, flagged.seed_penalty = _Always(), (0.5, 0.03)
    rng = np.random.default_rng(1)
    for level, pen in ((0, 0.5), (1, 0.03)):
        g = rng.integers(0, flagged.levels[level].size, size=(400, 3))
        a, b = plain.evaluate(level, g), flagged.evaluate(level, g)
        closes = a.q > 0
        assert closes.any() and (~closes & np.isfinite(a.theta)).any()
        np.testing.assert_allclose(b.theta[closes], a.theta[closes] - pen)
        np.testing.assert_array_equal(b.theta[~closes], a.theta[~closes])
        np.testing.assert_array_equal(b.q, a.q)
        np.testing.assert_array_equal(b.r, a.r)


def test_make_space_takes_the_checks_flag(reach_set, box_check):
    check = box_check[0]
    space = _space(reach_set, FAST, check=check)
    assert space.seed_flag is check.seed_flag(FAST.deep_seeds)
    assert space.seed_penalty == (FAST.deep_seed_penalty, FAST.deep_seed_penalty_upper)
    off = dataclasses.replace(FAST, deep_seed_penalty=0.0, deep_seed_penalty_upper=0.0)
    assert _space(reach_set, off, check=check).seed_flag is None


def test_plan_with_the_flag_is_deterministic(reach_set, box_check):
    check = box_check[0]
    results = []
    for _ in range(2):
        space = _space(reach_set, FAST, check=check)
        results.append(plan(space, check, FAST, seed=3))
    a, b = results
    assert [len(r.rounds) for r in a.runs] == [len(r.rounds) for r in b.runs]
    assert [r.success for r in a.runs] == [r.success for r in b.runs]
    assert any(r.success for r in a.runs)
    for ra, rb in zip(a.runs, b.runs, strict=True):
        if ra.success:
            np.testing.assert_array_equal(ra.chosen.units, rb.chosen.units)


def test_one_query_for_r_and_the_flag(reach_set, box_check):
    # with the check's own index the flag's k nearest give R too: the same R and sample
    check = box_check[0]
    off = dataclasses.replace(FAST, deep_seed_penalty=0.0, deep_seed_penalty_upper=0.0)
    plain = _space(reach_set, off, index=check.index)
    shared = _space(reach_set, FAST, check=check, index=check.index)
    assert shared.seed_flag.index is shared.reach_index
    g = np.random.default_rng(4).integers(0, shared.levels[0].size, size=(300, 3))
    a, b = plain.evaluate(0, g), shared.evaluate(0, g)
    np.testing.assert_array_equal(b.r, a.r)
    np.testing.assert_array_equal(b.sample, a.sample)
    np.testing.assert_array_equal(b.q, a.q)
    pos, nrm = shared.levels[0].positions[g], shared.levels[0].normals[g]
    want = np.where(a.q > 0, FAST.deep_seed_penalty * check.seed_flag(FAST.deep_seeds)(pos, nrm), 0)
    live = np.isfinite(a.theta)
    assert live.any() and (want[live] > 0).any()
    np.testing.assert_allclose(a.theta[live] - b.theta[live], want[live])
    np.testing.assert_array_equal(np.isfinite(b.theta), live)
