"""fgs extract: the criteria on shapes with known answers, invariances, CLI errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgs.extract.config import ExtractConfig
from fgs.extract.core import (
    ACCEPTED,
    NORMAL,
    PLANARITY,
    REASONS,
    SPARSE,
    SUPPORT,
    evaluate_candidates,
    extract_units,
)
from fgs.extract.reference import evaluate_candidate_reference
from fgs.geometry.sampling import min_distance_for, sample_surface_poisson
from fgs.geometry.transforms import rot_axis_angle

R = 0.0115
CFG = ExtractConfig()


def cloud_of(mesh: trimesh.Trimesh, seed: int = 0, per_disc: float = 80.0):
    rng = np.random.default_rng(seed)
    return sample_surface_poisson(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                  min_distance_for(per_disc, R), rng)


@pytest.fixture(scope="module")
def plate():
    pts, nrm = cloud_of(trimesh.creation.box((0.1, 0.1, 0.001)))
    top = nrm[:, 2] > 0.9  # one face of the plate: a square patch with a free border
    return pts[top], nrm[top]


def test_plane_patch_interior_accepted_border_band_rejected_by_support(plate):
    pts, nrm = plate
    fs = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(1))
    cand = pts[fs.candidates]
    to_border = 0.05 - np.abs(cand[:, :2]).max(axis=1)
    interior = to_border >= R
    assert interior.sum() > 50
    assert (fs.reason[interior] == ACCEPTED).all()
    # Within 0.5 r of the border the disc overhangs by > 19 % of its area: never a unit.
    band = (to_border < 0.5 * R) & (fs.n_neighbours >= CFG.min_points_per_disc)
    assert band.sum() > 20
    assert (fs.reason[band] == SUPPORT).all()
    # Switching support off accepts the band: it is the support criterion that rejects it.
    off = extract_units(pts, nrm, R, dataclasses.replace(CFG, support=False),
                        rng=np.random.default_rng(1))
    assert np.array_equal(off.candidates, fs.candidates)
    assert (off.reason[band] == ACCEPTED).all()
    assert fs.unit_normals[:, 2].min() > 0.999


def test_sphere_large_accepted_small_and_rod_rejected():
    big = extract_units(*cloud_of(trimesh.creation.icosphere(4, 0.06)), R, CFG)
    assert big.reason_counts()["accepted"] == len(big.candidates)
    # Outward unit normals on a sphere centred at the origin are radial.
    radial = big.unit_positions / np.linalg.norm(big.unit_positions, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, big.unit_normals).min() > 0.99
    small = extract_units(*cloud_of(trimesh.creation.icosphere(4, 0.008)), R, CFG)
    assert small.n_units == 0 and set(small.reason) <= {PLANARITY, NORMAL}
    rod_mesh = trimesh.creation.cylinder(0.002, 0.12, sections=48)
    rod = extract_units(*cloud_of(rod_mesh, per_disc=400), R, CFG)
    assert rod.n_units == 0
    assert (rod.reason == NORMAL).mean() > 0.8  # its normals turn all around the axis


def test_noise_above_planarity_threshold_rejected(plate):
    pts, nrm = plate
    rng = np.random.default_rng(3)
    inner = np.abs(pts[:, :2]).max(axis=1) < 0.03
    pts, nrm = pts[inner], nrm[inner]
    quiet = pts + rng.normal(0, 0.03 * R, (len(pts), 1)) * nrm
    noisy = pts + rng.normal(0, 0.2 * R, (len(pts), 1)) * nrm
    fq = extract_units(quiet, nrm, R, CFG)
    fn = extract_units(noisy, nrm, R, CFG)
    central = np.abs(quiet[fq.candidates][:, :2]).max(axis=1) < 0.03 - R
    assert (fq.reason[central] == ACCEPTED).all()
    assert fn.n_units == 0
    assert (fn.reason[fn.n_neighbours >= CFG.min_points_per_disc] == PLANARITY).all()


def test_sparse_cloud_rejected_as_sparse(plate):
    pts, nrm = plate
    fs = extract_units(pts[::8], nrm[::8], R, CFG)
    assert fs.n_units == 0 and (fs.reason == SPARSE).all()


def test_thin_plate_far_face_is_not_part_of_the_disc():
    # A 1 mm plate: the ball of radius r around a top point holds the bottom face too.
    pts, nrm = cloud_of(trimesh.creation.box((0.08, 0.08, 0.001)))
    fs = extract_units(pts, nrm, R, CFG)
    inner = np.abs(pts[fs.candidates][:, :2]).max(axis=1) < 0.04 - R
    assert (fs.reason[inner] == ACCEPTED).all()
    up = fs.unit_normals[:, 2] > 0
    assert up.sum() > 10 and (~up).sum() > 10  # units on both faces, normals outward
    assert np.abs(fs.unit_normals[:, 2]).min() > 0.999


def test_vectorised_criteria_match_scalar_reference():
    mesh = trimesh.creation.capsule(0.05, 0.02)  # flat-ish, curved and rejected regions
    pts, nrm = cloud_of(mesh, per_disc=40)
    pts = pts + np.random.default_rng(5).normal(0, 0.002, pts.shape)
    cand = np.arange(0, len(pts), max(1, len(pts) // 60))
    res = evaluate_candidates(pts, nrm, cand, R, CFG)
    seen = set()
    for k, i in enumerate(cand):
        reason, n_bar = evaluate_candidate_reference(pts, nrm, int(i), R, CFG)
        assert reason == res["reason"][k], (k, REASONS[reason], REASONS[res["reason"][k]])
        np.testing.assert_allclose(n_bar, res["unit_normal"][k], atol=1e-9)
        seen.add(reason)
    assert len(seen) >= 2


def test_rigid_motion_invariance():
    pts, nrm = cloud_of(trimesh.creation.box((0.06, 0.04, 0.1)))
    rot = rot_axis_angle(np.array([0.3, -0.5, 0.8]), np.array(1.1))
    t = np.array([0.4, -1.2, 0.7])
    a = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(2))
    b = extract_units(pts @ rot.T + t, nrm @ rot.T, R, CFG, rng=np.random.default_rng(2))
    assert np.array_equal(a.candidates, b.candidates)
    assert np.array_equal(a.reason, b.reason)
    np.testing.assert_allclose(a.unit_normals @ rot.T, b.unit_normals, atol=1e-9)
    np.testing.assert_allclose(a.centroid @ rot.T + t, b.centroid, atol=1e-9)
    assert a.object_radius == pytest.approx(b.object_radius)


def test_deterministic_given_generator(plate):
    pts, nrm = plate
    a = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(9))
    b = extract_units(pts, nrm, R, CFG, rng=np.random.default_rng(9))
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y


def test_candidates_are_spaced_and_cover_the_cloud(plate):
    from scipy.spatial import cKDTree

    pts, nrm = plate
    fs = extract_units(pts, nrm, R, CFG)
    cand = pts[fs.candidates]
    d, _ = cKDTree(cand).query(cand, k=2)
    assert d[:, 1].min() >= fs.spacing * (1 - 1e-9)
    gap, _ = cKDTree(cand).query(pts)
    assert gap.max() < 2 * fs.spacing


def test_radius_neighbourhoods_match_brute_force():
    from fgs.geometry.neighbours import radius_neighbourhoods

    rng = np.random.default_rng(4)
    pts = rng.random((400, 3))
    queries = rng.random((30, 3))
    nb = radius_neighbourhoods(queries, pts, 0.2)
    for q in range(30):
        ref = np.flatnonzero(np.linalg.norm(pts - queries[q], axis=1) <= 0.2)
        assert np.array_equal(nb.index[nb.indptr[q]:nb.indptr[q + 1]], ref)
    np.testing.assert_allclose(nb.sum(np.ones(len(nb.index))), nb.counts)
    empty = radius_neighbourhoods(queries[:0], pts, 0.2)
    assert len(empty.indptr) == 1 and len(empty.index) == 0


def test_artifact_round_trip(tmp_path, plate):
    from fgs.artifacts import fingertips
    from fgs.artifacts.core import Provenance

    pts, nrm = plate
    fs = extract_units(pts, nrm, R, CFG, normals_source="file")
    path = fingertips.write(tmp_path / "ft.h5", fs, Provenance(stage="extract", seed=3), "r1")
    back, prov = fingertips.read(path)
    assert prov.stage == "extract" and prov.seed == 3
    for f in dataclasses.fields(fs):
        a, b = getattr(fs, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
        else:
            assert a == b, f.name
    assert fingertips.fingertip_name(path) == "r1"
