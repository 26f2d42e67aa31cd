"""Mesh -> cloud: uniform surface samples, Poisson-disk thinning, outward face normals."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from fgs.geometry.sampling import (
    PACKING_DENSITY,
    min_distance_for,
    outward_winding_sign,
    poisson_disk_indices,
    poisson_disk_subsample,
    sample_surface_poisson,
    sample_surface_uniform,
)


def test_uniform_samples_lie_on_the_surface_and_follow_area():
    box = trimesh.creation.box((0.3, 0.1, 0.01))
    pts, nrm, _ = sample_surface_uniform(box.vertices, box.faces, 40000, np.random.default_rng(0))
    assert np.allclose(np.abs(pts).max(axis=0), [0.15, 0.05, 0.005], atol=1e-12)
    big = np.abs(nrm[:, 2]) > 0.9  # the two 0.3 x 0.1 faces hold 0.06 of 0.068 m²
    assert abs(big.mean() - 0.06 / 0.068) < 0.01


def test_poisson_disk_is_spaced_maximal_and_as_dense_as_calibrated():
    rng = np.random.default_rng(1)
    plane = trimesh.creation.box((0.2, 0.2, 1e-4))
    md = 0.004
    pts, nrm = sample_surface_poisson(plane.vertices, plane.faces, md, rng)
    d, _ = cKDTree(pts).query(pts, k=2)
    same_face = np.einsum("ij,ij->i", nrm, nrm[cKDTree(pts).query(pts, k=2)[1][:, 1]]) > 0
    assert d[same_face, 1].min() >= md * (1 - 1e-12)
    top = nrm[:, 2] > 0.9
    density = top.sum() / 0.04
    assert abs(density * md**2 / PACKING_DENSITY - 1) < 0.08


def test_poisson_disk_indices_cover_the_input():
    rng = np.random.default_rng(2)
    pts = rng.random((5000, 3)) * [1, 1, 0]
    keep = poisson_disk_indices(pts, 0.05, rng)
    tree = cKDTree(pts[keep])
    assert tree.query(pts)[0].max() <= 0.05
    assert tree.query(pts[keep], k=2)[0][:, 1].min() >= 0.05


def test_thin_part_faces_are_sampled_independently():
    plate = trimesh.creation.box((0.1, 0.1, 0.001))
    pts, nrm = sample_surface_poisson(plate.vertices, plate.faces, 0.004,
                                      np.random.default_rng(3))
    up, down = (nrm[:, 2] > 0.9).sum(), (nrm[:, 2] < -0.9).sum()
    assert abs(up - down) < 0.05 * up


def test_inverted_winding_is_flipped_outward():
    ball = trimesh.creation.icosphere(3, 0.05)
    inverted = ball.faces[:, ::-1]
    assert outward_winding_sign(ball.vertices, ball.faces) == 1.0
    assert outward_winding_sign(ball.vertices, inverted) == -1.0
    pts, nrm = sample_surface_poisson(ball.vertices, inverted, 0.01, np.random.default_rng(0))
    assert np.einsum("ij,ij->i", pts, nrm).min() > 0


def test_disc_density_matches_request():
    r = 0.0115
    ball = trimesh.creation.icosphere(4, 0.1)
    pts, _ = sample_surface_poisson(ball.vertices, ball.faces, min_distance_for(80, r),
                                    np.random.default_rng(4))
    counts = cKDTree(pts).query_ball_point(pts[::50], r, return_length=True)
    assert 65 < np.median(counts) < 95


def test_subsample_of_dense_cloud_is_poisson_disk():
    rng = np.random.default_rng(5)
    ball = trimesh.creation.icosphere(4, 0.05)
    pts, nrm, _ = sample_surface_uniform(ball.vertices, ball.faces, 50000, rng)
    keep = poisson_disk_subsample(pts, 0.006, rng, nrm)
    sub = pts[keep]
    assert cKDTree(sub).query(sub, k=2)[0][:, 1].min() >= 0.006
    assert cKDTree(sub).query(pts)[0].max() < 0.012
