"""Strip support (parts narrower than a pad) and scan borders (partial scans)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgs.extract.borders import grazing, scan_border
from fgs.extract.config import ExtractConfig
from fgs.extract.core import (
    ACCEPTED,
    REASONS,
    SUPPORT,
    evaluate_candidates,
    extract_units,
)
from fgs.extract.reference import evaluate_candidate_reference
from fgs.extract.support import DISC, SCAN_BORDER, STRIP
from fgs.geometry.sampling import min_distance_for, sample_surface_poisson
from fgs.sensor.depth import depth_jumps

R = 0.0115
CFG = ExtractConfig()
NO_STRIP = dataclasses.replace(CFG, strip=False)


def cloud_of(mesh: trimesh.Trimesh, seed: int = 0):
    rng = np.random.default_rng(seed)
    return sample_surface_poisson(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                  min_distance_for(80.0, R), rng)


def test_thin_strip_narrower_than_the_pad_gets_strip_units():
    # A 12 mm wide, 2 mm thick bar: narrower than the 23 mm disc, so no disc fits on it.
    pts, nrm = cloud_of(trimesh.creation.box((0.12, 0.012, 0.002)))
    off = extract_units(pts, nrm, R, NO_STRIP, rng=np.random.default_rng(1))
    on = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(1))
    assert off.n_units == 0
    assert on.n_units >= 10
    acc = on.reason == ACCEPTED
    assert (on.support_mode[acc] == STRIP).all()
    units = on.unit_positions
    # The pad lies on a face (not on the 2 mm sides), its whole length on the bar.
    assert np.abs(on.unit_normals[:, 2]).min() > 0.99
    assert np.abs(units[:, 0]).max() <= 0.06 - 0.6 * R + 1e-3
    assert np.abs(units[:, 1]).max() < 0.25 * 0.012


def test_thin_rod_gets_units_along_its_top():
    pts, nrm = cloud_of(trimesh.creation.cylinder(0.006, 0.15, sections=64))
    side = np.abs(nrm[:, 2]) < 0.5
    off = extract_units(pts[side], nrm[side], R, NO_STRIP, rng=np.random.default_rng(1))
    on = extract_units(pts[side], nrm[side], R, CFG, rng=np.random.default_rng(1))
    assert off.n_units == 0 and on.n_units >= 20
    # Each unit's normal is the rod's radial direction at the unit.
    radial = on.unit_positions[:, :2] / np.linalg.norm(on.unit_positions[:, :2], axis=1,
                                                       keepdims=True)
    assert np.einsum("ij,ij->i", radial, on.unit_normals[:, :2]).min() > 0.95
    assert np.abs(on.unit_normals[:, 2]).max() < 0.2


NO_RIDGE = dataclasses.replace(CFG, strip_ridge="never")
RIDGE = dataclasses.replace(CFG, strip_ridge="always")


def handle(radius: float = 0.014, inward: bool = False):
    """The side of a 15 cm cylinder (a round handle), its normals outward or flipped (the
    inside of a pipe of that radius)."""
    pts, nrm = cloud_of(trimesh.creation.cylinder(radius, 0.15, sections=96))
    side = np.abs(nrm[:, 2]) < 0.5
    return pts[side], (-1.0 if inward else 1.0) * nrm[side]


def test_a_round_handle_wider_than_the_pad_gets_ridge_units():
    # r = 14 mm: the disc curves 4.7 mm under the pad (planarity fails), and the facing surface
    # reaches past the disc on both sides (not narrow), so only the ridge rule accepts it.
    pts, nrm = handle()
    off = extract_units(pts, nrm, R, NO_RIDGE, rng=np.random.default_rng(1))
    on = extract_units(pts, nrm, R, RIDGE, rng=np.random.default_rng(1))
    assert off.n_units == 0
    assert on.n_units >= 0.8 * len(on.candidates)
    assert (on.support_mode[on.reason == ACCEPTED] == STRIP).all()
    radial = on.unit_positions[:, :2] / np.linalg.norm(on.unit_positions[:, :2], axis=1,
                                                       keepdims=True)
    assert np.einsum("ij,ij->i", radial, on.unit_normals[:, :2]).min() > 0.99
    # the units lie on the surface, the pad on the ridge line
    assert np.abs(np.linalg.norm(on.unit_positions[:, :2], axis=1) - 0.014).max() < 5e-4


def test_a_concave_surface_gets_no_ridge_units():
    # The inside of the same cylinder rises above the pad on both sides: nothing to rest on.
    pts, nrm = handle(inward=True)
    on = extract_units(pts, nrm, R, RIDGE, rng=np.random.default_rng(1))
    assert on.n_units == 0


def rounded_box(edge_radius: float, side: float = 0.06):
    """A cube whose edges are rounded with ``edge_radius`` (the hull of eight corner spheres)."""
    sphere = trimesh.creation.icosphere(3, edge_radius).vertices
    inset = side / 2 - edge_radius
    corners = np.array([[x, y, z] for x in (-inset, inset) for y in (-inset, inset)
                        for z in (-inset, inset)])
    return trimesh.convex.convex_hull((corners[:, None] + sphere[None]).reshape(-1, 3))


def test_rounded_box_edges_are_not_ridges():
    # Edges rounded with 4 mm: the band under a pad there is ±3 mm wide, a ridge of the pad's
    # radius (11.5 mm) gives ±5.1 mm; so no unit sits on an edge, unless that bound is lowered.
    # Nor beside one: a face next to a rounded edge ends on that side, it is no ridge.
    pts, nrm = cloud_of(rounded_box(0.004))
    on = extract_units(pts, nrm, R, RIDGE, rng=np.random.default_rng(2))
    off = extract_units(pts, nrm, R, NO_RIDGE, rng=np.random.default_rng(2))
    assert np.array_equal(on.reason, off.reason)
    low = extract_units(pts, nrm, R, dataclasses.replace(RIDGE, strip_ridge_min_radius=0.2),
                        rng=np.random.default_rng(2))
    gained = (low.reason == ACCEPTED) & (off.reason != ACCEPTED)
    assert gained.any()  # the bound is what keeps them out: the gained candidates are on edges
    assert np.abs(nrm[low.candidates[gained]]).max(axis=1).max() < 0.95


def test_ridges_are_the_fallback_of_a_space_without_force_closure():
    from fgs.config import PipelineConfig
    from fgs.extract.pipeline import closure_test

    closure = closure_test(PipelineConfig())
    # The handle alone: without ridges no unit, so no grasp; the fallback adds the ridges.
    pts, nrm = handle()
    wide = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(1), closure=closure)
    on = extract_units(pts, nrm, R, RIDGE, rng=np.random.default_rng(1))
    assert wide.ridge_fallback and wide.n_units == on.n_units > 0
    np.testing.assert_array_equal(wide.reason, on.reason)
    assert closure(wide.unit_positions, wide.unit_normals, wide.centroid, wide.object_radius)
    # Without strip support the ridges cannot add a unit: nothing is recorded as added.
    none = extract_units(pts, nrm, R, dataclasses.replace(CFG, strip=False),
                         rng=np.random.default_rng(1), closure=closure)
    assert none.n_units == 0 and not none.ridge_fallback
    # A box's faces close: its units are those without ridges.
    pts, nrm = cloud_of(rounded_box(0.008))
    boxed = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(2), closure=closure)
    off = extract_units(pts, nrm, R, NO_RIDGE, rng=np.random.default_rng(2))
    assert not boxed.ridge_fallback
    np.testing.assert_array_equal(boxed.reason, off.reason)
    # A space of more units than the fallback enumerates is taken to close, as the planner does.
    many = np.zeros((65, 3))
    assert closure(many, np.tile([0.0, 0.0, 1.0], (65, 1)), np.zeros(3), 1.0)


@pytest.mark.parametrize("shape", ["plate", "sphere"])
def test_wide_surfaces_are_unchanged_by_strip_support(shape):
    mesh = (trimesh.creation.box((0.1, 0.1, 0.001)) if shape == "plate"
            else trimesh.creation.icosphere(4, 0.03))
    pts, nrm = cloud_of(mesh)
    if shape == "plate":
        pts, nrm = pts[nrm[:, 2] > 0.9], nrm[nrm[:, 2] > 0.9]
    on = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(3))
    off = extract_units(pts, nrm, R, NO_STRIP, rng=np.random.default_rng(3))
    assert np.array_equal(on.reason, off.reason)
    assert (on.support_mode == DISC).all()
    assert (on.reason == SUPPORT).sum() > 0 or shape == "sphere"


@pytest.mark.parametrize("shape", ["bar", "handle", "rounded box"])
def test_strip_and_border_match_scalar_reference(shape):
    if shape == "bar":
        pts, nrm = cloud_of(trimesh.creation.box((0.1, 0.014, 0.002)))
    elif shape == "handle":
        pts, nrm = handle()
    else:
        pts, nrm = cloud_of(rounded_box(0.008))
    pts = pts + np.random.default_rng(5).normal(0, 0.0002, pts.shape)
    border = pts[:, 0] > 0.03
    cand = np.arange(0, len(pts), max(1, len(pts) // 80))
    res = evaluate_candidates(pts, nrm, cand, R, RIDGE, border=border)
    seen = set()
    for k, i in enumerate(cand):
        reason, _ = evaluate_candidate_reference(pts, nrm, int(i), R, RIDGE, border)
        assert reason == res["reason"][k], (k, REASONS[reason], REASONS[res["reason"][k]])
        seen.add((reason, int(res["support_mode"][k])))
    assert (ACCEPTED, STRIP) in seen and any(r != ACCEPTED for r, _ in seen)


@pytest.fixture(scope="module")
def half_seen_patch():
    """One face of a 10 cm plate whose x > 0 part the camera did not see (a scan border at x=0)."""
    pts, nrm = cloud_of(trimesh.creation.box((0.1, 0.1, 0.001)))
    keep = (nrm[:, 2] > 0.9) & (pts[:, 0] <= 0.0)
    pts, nrm = pts[keep], nrm[keep]
    border = pts[:, 0] > -0.002  # the last observed points before the unseen part
    return pts, nrm, border


def test_scan_border_waives_support_only_on_its_side(half_seen_patch):
    pts, nrm, border = half_seen_patch
    plain = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(1))
    seen = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(1), scan_border=border)
    cand = pts[seen.candidates]
    near_scan = (cand[:, 0] > -0.5 * R) & (np.abs(cand[:, 1]) < 0.05 - 1.5 * R)
    near_true = cand[:, 0] < -0.05 + 0.4 * R  # the plate's real edge, far from the scan border
    assert near_scan.sum() > 5 and near_true.sum() > 5
    assert (plain.reason[near_scan] == SUPPORT).all()
    assert (seen.reason[near_scan] == ACCEPTED).all()
    assert (seen.support_mode[near_scan] == SCAN_BORDER).all()
    # True borders still reject, as without scan borders (sparse right at the edge, else support).
    assert np.array_equal(seen.reason[near_true], plain.reason[near_true])
    assert (seen.reason[near_true] != ACCEPTED).all() and SUPPORT in seen.reason[near_true]
    # The per-unit flag: every waived unit's disc holds a scan-border point.
    waived = seen.support_mode[seen.unit_candidate] == SCAN_BORDER
    assert seen.unit_scan_border[waived].all() and not seen.unit_scan_border.all()
    assert seen.scan_border.sum() == border.sum() and not plain.scan_border.any()


def test_grazing_and_depth_jump_rules():
    pts = np.zeros((3, 3))
    nrm = np.array([[0, 0, 1.0], [np.sin(np.radians(75)), 0, np.cos(np.radians(75))],
                    [np.sin(np.radians(60)), 0, np.cos(np.radians(60))]])
    eye = np.array([0, 0, 1.0])
    assert grazing(pts, nrm, eye, 70.0).tolist() == [False, True, False]
    # A step: the far half (1.0 m) next to a nearer half (0.9 m); no returns in one corner.
    depth = np.full((6, 8), 1.0)
    depth[:, :4] = 0.9
    depth[0, 7] = np.nan
    jump = depth_jumps(depth)
    assert np.allclose(jump[:, 4:6], 0.1) and (jump[:, :4] == 0).all() and (jump[:, 6:] == 0).all()
    flags = scan_border(np.zeros((2, 3)), np.array([[0, 0, 1.0]] * 2), eye,
                        np.array([0.1, 0.0]), CFG)
    assert flags.tolist() == [True, False]


def test_units_sit_on_the_fitted_surface_not_on_a_noisy_sample():
    # A sphere: the fit is exact, units stay on it. A noisy plane: units land on the plane.
    sphere = extract_units(*cloud_of(trimesh.creation.icosphere(5, 0.05)), R, CFG)
    radius = np.linalg.norm(sphere.unit_positions, axis=1)
    assert np.abs(radius - 0.05).max() < 2e-4
    pts, nrm = cloud_of(trimesh.creation.box((0.1, 0.1, 0.001)))
    top = nrm[:, 2] > 0.9
    pts, nrm = pts[top].copy(), nrm[top]
    pts[:, 2] += np.random.default_rng(2).normal(0, 0.0005, len(pts))
    fit = extract_units(pts, nrm, R, CFG)
    raw = extract_units(pts, nrm, R, dataclasses.replace(CFG, unit_on_fit=False))
    assert fit.n_units == raw.n_units > 20
    z_fit = np.abs(fit.unit_positions[:, 2] - 0.0005)
    z_raw = np.abs(raw.unit_positions[:, 2] - 0.0005)
    assert np.median(z_fit) < 0.3 * np.median(z_raw)
    np.testing.assert_allclose(raw.unit_positions, pts[raw.candidates[raw.unit_candidate]])
    # A rod (strip units, a neighbourhood curved across only): units stay on it too.
    pts, nrm = cloud_of(trimesh.creation.cylinder(0.006, 0.15, sections=128))
    side = np.abs(nrm[:, 2]) < 0.5
    rod = extract_units(pts[side], nrm[side], R, CFG)
    assert rod.n_units > 10
    radial = np.linalg.norm(rod.unit_positions[:, :2], axis=1)
    assert np.abs(radial - 0.006).max() < 1e-4


def test_border_units_carry_the_fitted_surface_normal_not_the_camera_leaning_mean():
    # A 6 cm sphere seen from +z up to 80° incidence: a disc at the silhouette holds only the
    # side facing the camera, so its mean normal leans towards +z; the fitted normal does not.
    pts, nrm = cloud_of(trimesh.creation.icosphere(5, radius=0.06))
    keep = nrm[:, 2] > np.cos(np.radians(80))
    pts, nrm = pts[keep], nrm[keep]
    border = grazing(pts, nrm, np.array([0.0, 0.0, 0.7]), CFG.border_grazing_deg)
    out = {}
    for on in (False, True):
        cfg = dataclasses.replace(CFG, border_normal_fit=on)
        fs = extract_units(pts, nrm, R, cfg, rng=np.random.default_rng(1), scan_border=border)
        true = fs.unit_positions / np.linalg.norm(fs.unit_positions, axis=1, keepdims=True)
        err = np.degrees(np.arccos(np.clip((fs.unit_normals * true).sum(1), -1, 1)))
        out[on] = (fs, err)
    (off, e_off), (on, e_on) = out[False], out[True]
    assert np.array_equal(off.unit_candidate, on.unit_candidate)  # the same units
    b = on.unit_scan_border
    assert b.sum() >= 5 and np.median(e_on[b]) < 0.5 * np.median(e_off[b])
    np.testing.assert_array_equal(on.unit_normals[~b], off.unit_normals[~b])


def test_a_small_space_that_closes_keeps_its_ridges_in_reserve():
    """extract.ridge_reserve: a space of at most 64 units that does close keeps the units it
    would gain from ridges beside its own, not among them; a space without closure gets them
    as units (above), and ridge_reserve: false keeps none."""
    from fgs.config import PipelineConfig
    from fgs.extract.pipeline import closure_test

    closure = closure_test(PipelineConfig())
    bp, bn = cloud_of(rounded_box(0.002, side=0.032))
    hp, hn = handle()
    pts = np.concatenate([bp, hp + [0.2, 0.0, 0.0]])
    nrm = np.concatenate([bn, hn])

    def run(cfg, **kw):
        return extract_units(pts, nrm, R, cfg, rng=np.random.default_rng(3), **kw)

    kept, off, on = run(CFG, closure=closure), run(NO_RIDGE), run(RIDGE)
    assert not kept.ridge_fallback and 3 <= kept.n_units <= 64
    assert closure(kept.unit_positions, kept.unit_normals, kept.centroid, kept.object_radius)
    # the units are those found without ridges ...
    np.testing.assert_array_equal(kept.reason, off.reason)
    np.testing.assert_array_equal(kept.unit_positions, off.unit_positions)
    # ... and the reserve is what the ridges add, placed as the ridge run places it: the handle
    extra = np.isin(on.unit_candidate, off.unit_candidate, invert=True)
    assert extra.sum() > 0
    np.testing.assert_array_equal(kept.reserve_candidate, on.unit_candidate[extra])
    np.testing.assert_allclose(kept.reserve_positions, on.unit_positions[extra])
    np.testing.assert_allclose(kept.reserve_normals, on.unit_normals[extra])
    assert (kept.reserve_positions[:, 0] > 0.15).all()
    assert (on.reason[off.unit_candidate] == ACCEPTED).all()
    none = run(dataclasses.replace(CFG, ridge_reserve=False), closure=closure)
    assert len(none.reserve_positions) == 0 and none.n_units == kept.n_units
    # no closure test (strip_ridge: fallback without one): no reserve either
    assert len(run(CFG).reserve_positions) == 0
