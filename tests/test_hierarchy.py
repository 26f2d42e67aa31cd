"""fgs hierarchy core: nesting, sizes, neighbours, representatives, invariances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgs.geometry.transforms import rot_axis_angle
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import (
    MAX_LEVEL_RATIO,
    build_hierarchy,
    cut_labels,
    embedding,
    level_sizes,
    unit_distance,
)

CFG = HierarchyConfig()


def units(n=600, seed=0):
    """Units on a box-like blob: positions on a unit sphere scaled, normals radial."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3)) * [0.05, 0.03, 0.08]
    nrm = p / np.linalg.norm(p, axis=1, keepdims=True)
    c = p.mean(0)
    return p, nrm, c, float(np.linalg.norm(p - c, axis=1).max())


@pytest.fixture(scope="module")
def tree():
    p, n, c, L = units()
    return build_hierarchy(p, n, c, L, CFG), (p, n, c, L)


def test_level_sizes_as_configured(tree):
    h, _ = tree
    assert h.level_sizes == tuple(level_sizes(600, 4, 20))
    assert h.level_sizes[0] == 600 and h.level_sizes[-1] == 20 and len(h.levels) == 4
    ratios = np.array(h.level_sizes[1:]) / np.array(h.level_sizes[:-1])
    assert np.allclose(ratios, ratios.mean(), rtol=0.05)  # geometric spacing
    assert level_sizes(15, 4, 20) == [15]  # fewer units than the top: level 0 alone
    assert level_sizes(1000, 2, 20) == [1000, 20]
    # a level keeps at most 3/4 of the cells below it: a few units give fewer levels
    assert level_sizes(22, 4, 20) == [22]
    assert level_sizes(29, 4, 20) == [29, 20]
    assert level_sizes(50, 4, 20) == [50, 37, 27, 20]
    for n in range(21, 400):
        sizes = level_sizes(n, 4, 20)
        assert sizes[0] == n and (len(sizes) == 1 or sizes[-1] == 20) and len(sizes) <= 4
        assert all(b <= MAX_LEVEL_RATIO * a + 1 for a, b in zip(sizes[:-1], sizes[1:], strict=True))


def test_nesting_every_cell_in_exactly_one_parent(tree):
    h, _ = tree
    for lo, hi in zip(h.levels[:-1], h.levels[1:], strict=True):
        assert ((lo.parent >= 0) & (lo.parent < hi.size)).all()
        for i in range(hi.size):
            kids = hi.children_of(i)
            assert (lo.parent[kids] == i).all()
            merged = np.sort(np.concatenate([lo.members_of(c) for c in kids]))
            assert np.array_equal(merged, hi.members_of(i))
        assert np.array_equal(np.sort(hi.children), np.arange(lo.size))
        assert np.array_equal(np.sort(hi.members), np.arange(h.n_units))
    assert (h.levels[-1].parent == -1).all()


def test_neighbours_are_siblings_and_cousins_and_symmetric(tree):
    h, _ = tree
    n_lv = len(h.levels)
    for k, level in enumerate(h.levels):
        pairs = {(i, int(j)) for i in range(level.size) for j in level.neighbours_of(i)}
        assert all((j, i) in pairs for i, j in pairs)
        assert all(i != j for i, j in pairs)
        for i in range(level.size):
            nb = set(level.neighbours_of(i).tolist())
            if k + 1 >= n_lv:
                expect = set(range(level.size)) - {i}  # top cells: siblings under one root
            else:
                par = h.levels[k].parent
                up = h.levels[k + 1].parent
                gp = up[par] if k + 2 < n_lv else np.full(level.size, -1)
                sib = {j for j in range(level.size) if par[j] == par[i]}
                cousins = {j for j in range(level.size)
                           if par[j] != par[i] and gp[j] == gp[i]}
                expect = (sib | cousins) - {i}
            assert nb == expect


def test_representatives_are_median_position_and_mean_normal(tree):
    h, (p, n, _, _) = tree
    assert np.array_equal(h.levels[0].positions, p)
    for level in h.levels[1:]:
        for i in range(level.size):
            m = level.members_of(i)
            np.testing.assert_allclose(level.positions[i], np.median(p[m], axis=0), atol=1e-15)
            mean = n[m].sum(0)
            np.testing.assert_allclose(level.normals[i], mean / np.linalg.norm(mean), atol=1e-12)


def test_embedding_distance_is_the_unit_distance():
    p, n, _, L = units(20)
    x = embedding(p, n, L, 2.5)
    for i, j in [(0, 1), (3, 17), (5, 9)]:
        ref = unit_distance(p[i], n[i], p[j], n[j], L, 2.5)
        assert np.linalg.norm(x[i] - x[j]) == pytest.approx(ref)


def test_cut_labels_match_a_union_find_replay():
    from scipy.cluster.hierarchy import linkage

    p, n, _, L = units(120, seed=3)
    link = linkage(embedding(p, n, L, 1.0), "ward")
    for k in (1, 7, 40, 119, 120):
        parent = list(range(2 * 120 - 1))  # replay the first 120 - k merges
        for m in range(120 - k):
            a, b = int(link[m, 0]), int(link[m, 1])
            parent[a] = parent[b] = 120 + m

        def root(x, parent=parent):
            while parent[x] != x:
                x = parent[x]
            return x

        ref = [root(i) for i in range(120)]
        assert np.array_equal(cut_labels(link, 120, k), ref)
        assert len(set(ref)) == k


def test_rigid_motion_invariance_of_structure(tree):
    h, (p, n, c, L) = tree
    rot = rot_axis_angle(np.array([0.2, 1.0, -0.4]), np.array(2.0))
    t = np.array([1.0, -2.0, 0.5])
    g = build_hierarchy(p @ rot.T + t, n @ rot.T, c @ rot.T + t, L, CFG)
    assert g.level_sizes == h.level_sizes
    for a, b in zip(h.levels, g.levels, strict=True):
        for name in ("parent", "members", "members_indptr", "neighbours", "children"):
            assert np.array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_allclose(a.normals @ rot.T, b.normals, atol=1e-12)
    np.testing.assert_allclose(h.levels[0].positions @ rot.T + t, g.levels[0].positions)
    # The coordinate-wise median (docs/CONVENTIONS.md §3) follows translations, not rotations.
    moved = build_hierarchy(p + t, n, c + t, L, CFG)
    for a, b in zip(h.levels, moved.levels, strict=True):
        np.testing.assert_allclose(a.positions + t, b.positions, atol=1e-12)


def test_deterministic(tree):
    h, (p, n, c, L) = tree
    g = build_hierarchy(p, n, c, L, CFG)
    for a, b in zip(h.levels, g.levels, strict=True):
        for f in dataclasses.fields(a):
            assert np.array_equal(getattr(a, f.name), getattr(b, f.name))
    assert np.array_equal(h.linkage, g.linkage)


def test_few_units_give_fewer_levels():
    p, n, c, L = units(12)
    h = build_hierarchy(p, n, c, L, CFG)
    assert h.level_sizes == (12,)
    assert len(h.levels[0].neighbours) == 12 * 11  # all siblings under the root
    one = build_hierarchy(p[:1], n[:1], c, L, CFG)
    assert one.level_sizes == (1,) and len(one.levels[0].neighbours) == 0


def test_other_linkages_and_alpha():
    p, n, c, L = units(200)
    for method in ("average", "complete", "single"):
        h = build_hierarchy(p, n, c, L, dataclasses.replace(CFG, linkage=method))
        assert h.level_sizes[-1] == 20
    flat = build_hierarchy(p, n, c, L, dataclasses.replace(CFG, alpha=0.0))
    assert flat.level_sizes == build_hierarchy(p, n, c, L, CFG).level_sizes
