"""The hand in unseen space (check (c) on scans) and the observed-surface record of plans.h5."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest
import trimesh

from fgs.artifacts import plans as artifact
from fgs.artifacts.core import Provenance
from fgs.hand import load_hand
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.config import PlanConfig
from fgs.plan.core import make_space, plan
from fgs.plan.unseen import UnseenSpace, inside_reference, link_points
from fgs.quality.config import QualityConfig
from fgs.reach.config import ReachConfig
from fgs.reach.core import build_reach_set
from fgs.reach.query import ReachIndex

CFG = PlanConfig(runs=6, maxiter=60, max_rounds=6)


def _view(depth: np.ndarray, cam2obj: np.ndarray | None = None) -> UnseenSpace:
    """One 100 × 100 px view, f = 100 px, principal point at the centre."""
    obj2cam = np.eye(4) if cam2obj is None else np.linalg.inv(cam2obj)
    return UnseenSpace(depth[None], obj2cam[None], 100.0, 100.0, 50.0, 50.0, margin=0.005)


def _square(z: float) -> np.ndarray:
    d = np.full((100, 100), np.nan)
    d[30:70, 30:70] = z  # a wall at depth z seen through pixels 30..69
    return d


def test_behind_the_observed_surface_and_inside_the_silhouette_is_unseen():
    sp = _view(_square(0.5))
    pts = np.array([[0.0, 0.0, 0.6],    # behind the wall, centre pixel
                    [0.0, 0.0, 0.503],  # behind it by less than the margin
                    [0.0, 0.0, 0.4],    # in front of it: the ray passed through
                    [0.3, 0.0, 0.6],    # projects outside the silhouette (u = 100)
                    [0.0, 0.0, -0.6]])  # behind the camera
    np.testing.assert_array_equal(sp.inside(pts), [True, False, False, False, False])


def test_one_view_that_sees_a_point_free_makes_it_free():
    flip = np.diag([-1.0, 1.0, -1.0, 1.0])  # a camera on the other side, looking back
    flip[2, 3] = 1.0
    two = UnseenSpace(np.stack([_square(0.5), _square(0.2)]),
                      np.stack([np.eye(4), np.linalg.inv(flip)]), 100.0, 100.0, 50.0, 50.0)
    # z = 0.6 in view 0 is behind its wall; in view 1 it is 0.4 deep, behind the 0.2 wall too
    assert two.inside(np.array([0.0, 0.0, 0.6]))
    # z = 0.9: view 0 hides it, view 1 sees it at depth 0.1, in front of its wall
    assert not two.inside(np.array([0.0, 0.0, 0.9]))


def test_vectorised_test_matches_the_scalar_reference():
    rng = np.random.default_rng(3)
    depth = _square(0.5)
    depth[40:45, 30:70] = 0.45  # a step
    depth[60:62, 50:52] = np.nan  # a hole
    flip = np.diag([-1.0, 1.0, -1.0, 1.0])
    flip[2, 3] = 1.1
    sp = UnseenSpace(np.stack([depth, _square(0.55)]), np.stack([np.eye(4), np.linalg.inv(flip)]),
                     100.0, 100.0, 50.0, 50.0, margin=0.004)
    pts = rng.uniform([-0.15, -0.15, 0.3], [0.15, 0.15, 0.8], size=(4000, 3))
    got = sp.inside(pts.reshape(40, 100, 3)).reshape(-1)
    want = np.array([inside_reference(sp, p) for p in pts])
    np.testing.assert_array_equal(got, want)
    assert 0 < want.sum() < len(want)  # both answers occur


# --- check (c) with the unseen space ------------------------------------------------------------
@pytest.fixture(scope="module")
def hand():
    return load_hand("barrett_bh8_282")


@pytest.fixture(scope="module")
def box(hand):
    reach_set = build_reach_set(hand, ReachConfig(samples=30_000, batch=30_000, pinch_rounds=0),
                                np.random.default_rng(0))
    mesh = trimesh.creation.box(extents=(0.07, 0.07, 0.195))
    pts, faces = trimesh.sample.sample_surface_even(mesh, 3000, seed=1)
    normals = mesh.face_normals[faces]
    c = pts.mean(0)
    tree = build_hierarchy(pts[::10], normals[::10], c, float(np.linalg.norm(pts - c, axis=1).max()),
                           HierarchyConfig())
    return reach_set, tree, pts, normals


def _plan(box, hand, unseen, cfg=CFG):
    reach_set, tree, pts, _ = box
    space = make_space(tree, ReachIndex(reach_set), cfg, QualityConfig())
    check = FinalCheck.from_config(reach_set, hand, pts, cfg, QualityConfig(), unseen=unseen)
    return plan(space, check, cfg, seed=5), check


def _camera_above(height: float) -> np.ndarray:
    """A camera at z = height looking down (−z) at the origin."""
    pose = np.diag([1.0, -1.0, -1.0, 1.0])
    pose[2, 3] = height
    return pose


def test_an_unseen_space_that_hides_nothing_changes_nothing(box, hand):
    free = _view(np.full((100, 100), np.nan), _camera_above(1.0))
    base, _ = _plan(box, hand, None)
    same, _ = _plan(box, hand, free)
    assert [h.reason for r in base.runs for h in r.rounds] == \
        [h.reason for r in same.runs for h in r.rounds]
    assert base.success_rate > 0


def test_a_hand_behind_what_the_camera_saw_is_rejected(box, hand):
    # The camera saw a wall 1 cm below itself over its whole image: everything beyond is unseen,
    # so every posture whose palm lies in view fails (c) as 'unseen'.
    wall = _view(np.full((100, 100), 0.01), _camera_above(1.0))
    res, _ = _plan(box, hand, wall)
    reasons = [h.reason for r in res.runs for h in r.rounds]
    assert res.success_rate == 0 and "unseen" in reasons
    off, _ = _plan(box, hand, wall, dataclasses.replace(CFG, unseen_space=False))
    assert off.success_rate > 0
    # the paper's check (the rigidly aligned sample) is held to the same rule
    code = dataclasses.replace(CFG, final_check="code", residual_max=10.0)
    res, _ = _plan(box, hand, wall, code)
    assert res.success_rate == 0 and "unseen" in [h.reason for r in res.runs for h in r.rounds]


def test_unseen_hit_matches_a_loop_over_link_points(box, hand):
    depth = np.full((100, 100), np.nan)
    depth[:, :50] = 0.9  # a wall seen over the half x < 0 of the image
    sp = _view(depth, _camera_above(1.0))
    res, check = _plan(box, hand, None)
    palms = np.array([h.palm2obj for r in res.runs for h in r.rounds])
    joints = np.array([h.joints for r in res.runs for h in r.rounds])
    palms[::2, 2, 3] += 2.0  # every other hand lifted behind the camera: seen as free
    check.unseen = sp
    check._unseen_links = [i for i in range(hand.n_links) if i not in hand.pad_links]
    pts, owner = link_points(hand, check._unseen_links, spacing=0.006)
    check._unseen_pts = [pts[owner == li] for li in check._unseen_links]
    frames = check._link2obj(palms, joints)
    got = check._unseen_hit(frames)
    for b in range(len(frames)):
        want = -1
        for li in check._unseen_links:
            f = frames[b, li]
            if any(inside_reference(sp, f[:3, :3] @ p + f[:3, 3]) for p in pts[owner == li]):
                want = li
                break
        assert got[b] == want
    assert (got >= 0).any() and (got < 0).any()


# --- plans.h5: contacts on observed surface ---------------------------------------------------
def test_plans_record_per_contact_whether_it_is_observed(box, hand, tmp_path):
    res, _ = _plan(box, hand, None)
    hyps = [h for r in res.runs for h in r.rounds]
    gaps = np.array([h.observed_gap for h in hyps])
    assert np.isfinite(gaps).all()
    np.testing.assert_array_equal(np.array([h.contact_observed for h in hyps]),
                                  gaps <= CFG.observed_distance)
    passed = [h for h in hyps if h.passed]
    assert passed and all(h.contact_observed.all() for h in passed)  # fingers on the cloud
    path = artifact.write(tmp_path / "plans.h5", res, Provenance(stage="plan", config={}, seed=5))
    back, _ = artifact.read(path, check_fresh=False)
    np.testing.assert_allclose([h.observed_gap for r in back.runs for h in r.rounds], gaps)
    # a schema-2 file has no record: read as unknown (NaN, not observed)
    with h5py.File(path, "r+") as f:
        del f["rounds/observed_gap"], f["rounds/contact_observed"]
        f.attrs["schema_version"] = 2
    old, _ = artifact.read(path, check_fresh=False)
    h0 = old.runs[0].rounds[0]
    assert np.isnan(h0.observed_gap).all() and not h0.contact_observed.any()


def test_one_view_is_a_one_sided_cloud_for_the_touch_check(box, hand):
    reach_set, _, pts, normals = box
    one = _view(np.full((100, 100), np.nan), _camera_above(1.0))
    two = UnseenSpace(np.stack([one.depth[0], one.depth[0]]), np.stack([one.obj2cam[0]] * 2),
                      100.0, 100.0, 50.0, 50.0)
    sides = [FinalCheck.from_config(reach_set, hand, pts, CFG, QualityConfig(), normals=normals,
                                    unseen=u).one_sided for u in (None, one, two)]
    assert sides == [False, True, False]
    assert FinalCheck.from_config(reach_set, hand, pts, CFG, QualityConfig(), normals=normals,
                                  one_sided=True).one_sided

