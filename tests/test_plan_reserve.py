"""The reserve of a small space (fgs.plan.reserve): searched only when no grasp of the units
can pass the final check, and the exact question that decides it."""

from __future__ import annotations

import dataclasses
from itertools import permutations

import numpy as np
import pytest
import trimesh

from fgs.errors import NoResultError
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space
from fgs.plan.reserve import RESERVE, UNITS, candidate_grasps, choose_space, passable
from fgs.quality.config import QualityConfig
from fgs.reach.query import ReachIndex

CFG = PlanConfig(runs=2, maxiter=50)


@pytest.fixture(scope="module")
def box():
    """A 7 x 7 x 19.5 cm box: its cloud, and a hierarchy over 30 of its points (the units)
    whose widened one adds 6 more (the reserve)."""
    mesh = trimesh.creation.box(extents=(0.07, 0.07, 0.195))
    pts, faces = trimesh.sample.sample_surface_even(mesh, 3000, seed=1)
    normals = mesh.face_normals[faces]
    c = pts.mean(0)
    radius = float(np.linalg.norm(pts - c, axis=1).max())
    units, extra = np.arange(0, 3000, 100), np.arange(50, 650, 100)
    tree = build_hierarchy(pts[units], normals[units], c, radius, HierarchyConfig(),
                           reserve=(pts[extra], normals[extra]))
    return tree, pts, normals


class _Check:
    """A final check that passes exactly the ordered contact triples in ``passing``."""

    def __init__(self, positions: np.ndarray, passing=()) -> None:
        self.positions = positions
        self.passing = {tuple(g) for g in passing}
        self.asked: list[tuple[int, ...]] = []

    def batch(self, contacts, normals_out, q, r, sample):
        ids = [tuple(int(np.flatnonzero((self.positions == p).all(1))[0]) for p in c)
               for c in contacts]
        self.asked += ids
        return [("" if g in self.passing else "fit", None) for g in ids]


def _space(tree, reach_set):
    return make_space(tree, ReachIndex(reach_set), CFG, QualityConfig())


def test_the_widened_hierarchy_begins_with_the_units(box):
    tree, _, _ = box
    assert tree.widened is not None and tree.widened.widened is None
    assert tree.n_units == 30 and tree.widened.n_units == 36
    np.testing.assert_array_equal(tree.widened.levels[0].positions[:30], tree.levels[0].positions)
    # the units' hierarchy is the one built without a reserve
    alone = build_hierarchy(tree.levels[0].positions, tree.levels[0].normals, tree.centroid,
                            tree.object_radius, HierarchyConfig())
    assert alone.widened is None and alone.level_sizes == tree.level_sizes
    np.testing.assert_array_equal(alone.linkage, tree.linkage)
    empty = build_hierarchy(tree.levels[0].positions, tree.levels[0].normals, tree.centroid,
                            tree.object_radius, HierarchyConfig(),
                            reserve=(np.zeros((0, 3)), np.zeros((0, 3))))
    assert empty.widened is None


def test_candidate_grasps_are_every_admissible_closing_assignment_best_first(box, reach_set):
    tree, _, _ = box
    space = _space(tree, reach_set)
    g, q, r, sample = candidate_grasps(space)
    # scalar reference: every ordered triple of distinct units, one at a time
    lv, want = space.levels[0], set()
    for i in range(lv.size):
        for j in range(lv.size):
            for k in range(lv.size):
                t = np.array([[i, j, k]])
                if space.admissible(0, t)[0] and lv.quality(t)[0] > 0:
                    want.add((i, j, k))
    assert {tuple(x) for x in g.tolist()} == want and len(g) == len(want) > 0
    theta = q - space.beta * r
    assert (np.diff(theta) <= 1e-12).all()
    np.testing.assert_allclose(q, lv.quality(g))
    # every assignment of a closing triple closes (Q is a function of the contact set)
    for t in g[:5]:
        for p in permutations(t):
            assert tuple(p) in want


def test_passable_stops_at_the_first_pass_and_checks_all_otherwise(box, reach_set):
    tree, _, _ = box
    space = _space(tree, reach_set)
    g, *_ = candidate_grasps(space)
    positions = space.levels[0].positions
    none = _Check(positions)
    assert passable(space, none, check_max=10 ** 6) == (False, len(g))
    assert sorted(none.asked) == sorted(map(tuple, g.tolist()))
    # one passing grasp ranked 30th: the first chunk (8) misses it, the second (32) finds it
    one = _Check(positions, [tuple(g[30])])
    assert passable(space, one, check_max=10 ** 6) == (True, 8 + 32)
    # beyond check_max failures a space is taken to pass, as beyond 64 units
    assert passable(space, _Check(positions), check_max=50) == (True, 50)
    space.ENUMERATE_UNITS = 10  # a space larger than the closure test enumerates
    asked = _Check(positions)
    assert passable(space, asked) == (True, 0) and asked.asked == []


def test_choose_space_searches_the_reserve_only_when_no_grasp_of_the_units_passes(box,
                                                                                    reach_set):
    tree, _, _ = box

    def make(t):
        return _space(t, reach_set)

    positions = tree.levels[0].positions
    g, *_ = candidate_grasps(make(tree))
    space, searched = choose_space(tree, make, _Check(positions, [tuple(g[0])]))
    assert searched == UNITS and space.levels[0].size == 30
    space, searched = choose_space(tree, make, _Check(positions), check_max=10 ** 6)
    assert searched == RESERVE and space.levels[0].size == 36
    # more candidate grasps than check_max that all fail: taken to pass, as beyond 64 units
    g_n = len(g)
    space, searched = choose_space(tree, make, _Check(positions), check_max=g_n - 1)
    assert searched == UNITS
    # without a reserve nothing is asked
    plain = dataclasses.replace(tree, widened=None)
    asked = _Check(positions)
    space, searched = choose_space(plain, make, asked)
    assert searched == UNITS and asked.asked == []
    # units too few for a grasp: the reserve is the only chance
    few = build_hierarchy(positions[:2], tree.levels[0].normals[:2], tree.centroid,
                          tree.object_radius, HierarchyConfig(),
                          reserve=(tree.widened.levels[0].positions[30:],
                                   tree.widened.levels[0].normals[30:]))
    with pytest.raises(NoResultError):
        make(few)
    space, searched = choose_space(few, make, _Check(positions))
    assert searched == RESERVE and space.levels[0].size == 8


def test_the_real_check_keeps_the_units_of_a_box(box, reach_set, hand):
    """On the box the units give grasps the hand can take: the reserve stays out, decided on
    the first chunk."""
    tree, pts, normals = box
    check = FinalCheck.from_config(reach_set, hand, pts, CFG, QualityConfig(), normals=normals)
    ok, checked = passable(_space(tree, reach_set), check)
    assert ok and 0 < checked <= 8
    space, searched = choose_space(tree, lambda t: _space(t, reach_set), check)
    assert searched == UNITS and space.levels[0].size == 30


def test_the_reserve_through_the_cli(tmp_path, tiny_pipeline, capsys):
    """extract -> hierarchy -> plan on a small cube beside a round handle: the cube's units
    close, so the handle's ridges are held in reserve, the hierarchy is built with and without
    them, and the plan records which it searched."""
    from conftest import assert_one_line_error, rrd_entities
    from conftest import run_cli as run

    from fgs.artifacts import fingertips, hierarchy, plans

    mesh = tmp_path / "cube_and_handle.stl"
    handle = trimesh.creation.cylinder(0.014, 0.12, sections=96)
    handle.apply_translation([0.2, 0.0, 0.0])
    trimesh.util.concatenate([trimesh.creation.box((0.032,) * 3), handle]).export(mesh)
    ft, hi, pl = tmp_path / "fingertips.h5", tmp_path / "hierarchy.h5", tmp_path / "plans.h5"
    code, out, err = run(["extract", str(mesh), "-o", str(ft), "--record",
                          str(tmp_path / "extract.rrd")], capsys)
    assert code == 0, err
    assert "in reserve" in out
    assert {"/object/reserve/points", "/object/reserve/discs"} <= rrd_entities(
        tmp_path / "extract.rrd")
    space, _ = fingertips.read(ft)
    assert 3 <= space.n_units <= 64 and len(space.reserve_positions) > 10
    # the reserve lies along the handle's round side; its units on the cube and the handle's ends
    assert (space.reserve_positions[:, 0] > 0.15).all()
    assert (np.abs(space.reserve_normals[:, 2]) < 0.1).all()
    on_handle = space.unit_positions[:, 0] > 0.15
    assert (np.abs(space.unit_normals[on_handle, 2]) > 0.99).all() and (~on_handle).sum() >= 6
    assert fingertips.summary(ft)["n_reserve"] == len(space.reserve_positions)
    code, out, err = run(["hierarchy", str(ft), "-o", str(hi)], capsys)
    assert code == 0, err
    assert "with reserve" in out
    tree, _ = hierarchy.read(hi)
    assert tree.n_units == space.n_units
    assert tree.widened.n_units == space.n_units + len(space.reserve_positions)
    np.testing.assert_array_equal(tree.widened.levels[0].positions[space.n_units:],
                                  space.reserve_positions)
    assert hierarchy.summary(hi)["n_units_widened"] == tree.widened.n_units
    # a malformed reserve is refused on one line, nothing written
    import h5py

    bad = tmp_path / "bad.h5"
    bad.write_bytes(ft.read_bytes())
    with h5py.File(bad, "a") as f:
        del f["reserve/positions"]
        f["reserve/positions"] = np.zeros(4)
    code, _, err = run(["hierarchy", str(bad), "-o", str(tmp_path / "bad_h.h5")], capsys)
    assert_one_line_error(code, err, tmp_path / "bad_h.h5", "/reserve/positions")
    code, out, err = run(["plan", str(hi), str(tiny_pipeline / "reach.h5"), "-o", str(pl),
                          "--runs", "2", "--set", "plan.maxiter=15", "--set",
                          "plan.max_rounds=3"], capsys)
    assert code == 0, err
    result, _ = plans.read(pl)
    assert result.searched in (UNITS, RESERVE)
    want = tree.n_units if result.searched == UNITS else tree.widened.n_units
    assert result.units == want
    assert plans.summary(pl)["searched"] == result.searched
