"""The access test of fgs.plan.access: room in front of a unit for the distal link."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.geometry.transforms import random_rotation
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.access import blocked_levels, blocked_reference, blocked_units
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space
from fgs.quality.config import QualityConfig

R, H0, H1 = 0.0115, 0.004, 0.02


def _floor_and_wall(step=0.002):
    """A floor z = 0 (x, y in [-0.06, 0.06]) and a wall x = 0.03 rising to z = 0.05."""
    g = np.arange(-0.06, 0.06 + 1e-9, step)
    fx, fy = np.meshgrid(g, g)
    floor = np.stack([fx.ravel(), fy.ravel(), np.zeros(fx.size)], 1)
    wy, wz = np.meshgrid(g, np.arange(0.0, 0.05 + 1e-9, step))
    wall = np.stack([np.full(wy.size, 0.03), wy.ravel(), wz.ravel()], 1)
    return np.vstack([floor, wall])


def test_a_unit_beside_a_wall_is_blocked_one_in_the_open_is_not():
    pts = _floor_and_wall()
    units = np.array([[0.025, 0.0, 0.0], [0.02, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, 0.0]])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    got = blocked_units(pts, units, normals, R, H0, H1)
    # the wall is 5 and 10 mm from the first two axes (< r), 60 and 30 mm from the others
    np.testing.assert_array_equal(got, [True, True, False, False])


def test_the_disc_s_own_surface_and_a_gentle_concavity_do_not_block():
    # inside of a cylinder of radius 37 mm (a mug): the wall rises 1.8 mm at the pad's edge
    a = np.linspace(-np.pi, np.pi, 400)
    z = np.linspace(-0.03, 0.03, 60)
    aa, zz = np.meshgrid(a, z)
    pts = np.stack([0.037 * np.cos(aa).ravel(), 0.037 * np.sin(aa).ravel(), zz.ravel()], 1)
    unit = np.array([[0.037, 0.0, 0.0]])
    inward = np.array([[-1.0, 0.0, 0.0]])  # the inner surface's outward normal points in
    assert not blocked_units(pts, unit, inward, R, H0, H1)[0]
    # the same unit with a column reaching across the mug hits the far wall
    assert blocked_units(pts, unit, inward, R, H0, 0.08)[0]


def test_vectorised_matches_the_scalar_reference():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.05, 0.05, (600, 3))
    units = rng.uniform(-0.04, 0.04, (40, 3))
    normals = rng.normal(size=(40, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for max_points in (0, 2):
        got = blocked_units(pts, units, normals, R, H0, H1, max_points)
        ref = [blocked_reference(pts, u, n, R, H0, H1, max_points)
               for u, n in zip(units, normals, strict=True)]
        np.testing.assert_array_equal(got, ref)
    assert 0 < got.sum() < len(got)  # the case is not trivial


def test_invariant_under_rigid_motion():
    pts = _floor_and_wall()
    units = np.array([[0.025, 0.0, 0.0], [0.02, 0.01, 0.0], [-0.03, 0.0, 0.0]])
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    rot = random_rotation(np.random.default_rng(5))
    t = np.array([0.3, -0.2, 0.1])
    base = blocked_units(pts, units, normals, R, H0, H1)
    moved = blocked_units(pts @ rot.T + t, units @ rot.T + t, normals @ rot.T, R, H0, H1)
    np.testing.assert_array_equal(base, moved)


def _plate_hierarchy(n=60, seed=0):
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-0.08, 0.08, (n, 2)), np.zeros(n)]
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    return build_hierarchy(pts, nrm, pts.mean(0), 0.1, HierarchyConfig(levels=3, top_size=5))


def test_a_node_is_blocked_when_most_of_its_units_are():
    tree = _plate_hierarchy()
    n0 = len(tree.levels[0].positions)
    unit = np.zeros(n0, bool)
    unit[: n0 // 2 + 5] = True
    levels = blocked_levels(tree, unit)
    np.testing.assert_array_equal(levels[0], unit)
    for lvl in range(1, len(tree.levels)):
        lv = tree.levels[lvl]
        members = [np.array([i]) for i in range(n0)]
        for up in range(1, lvl + 1):
            ind, ch = tree.levels[up].children_indptr, tree.levels[up].children
            members = [np.concatenate([members[c] for c in ch[ind[i]:ind[i + 1]]])
                       for i in range(len(ind) - 1)]
        want = [unit[m].mean() > 0.5 for m in members]
        np.testing.assert_array_equal(levels[lvl], want)
        assert len(levels[lvl]) == len(lv.positions)


def test_the_search_space_leaves_blocked_units_out():
    tree = _plate_hierarchy()
    units = tree.levels[0]
    # a wall of points standing over the units with x > 0.04
    over = units.positions[units.positions[:, 0] > 0.04] + [0.0, 0.0, 0.01]
    cfg = PlanConfig(access=True)

    class _Index:
        def query(self, positions, normals):
            return np.zeros(len(positions)), np.zeros(len(positions), np.int64)

    space = make_space(tree, _Index(), cfg, QualityConfig(), cloud=np.vstack([units.positions,
                                                                              over]))
    blocked = space.blocked[0]
    np.testing.assert_array_equal(blocked, units.positions[:, 0] > 0.04 - 1e-12)
    rng = np.random.default_rng(1)
    g = np.stack([rng.choice(len(blocked), 3, replace=False) for _ in range(300)])
    ok = space.admissible(0, g)
    assert not ok[blocked[g].any(1)].any()
    free = make_space(tree, _Index(), PlanConfig(access=False), QualityConfig(),
                      cloud=np.vstack([units.positions, over]))
    assert free.blocked is None
    assert free.admissible(0, g).sum() > ok.sum()


@pytest.mark.parametrize("key,value", [("access_radius", 0.0), ("access_height_max", -1.0)])
def test_out_of_range_access_keys_are_rejected(key, value):
    from fgs.config import load_config
    from fgs.errors import ConfigError

    with pytest.raises(ConfigError, match=rf"plan\.{key}"):
        load_config(None, [f"plan.{key}={value}"])
