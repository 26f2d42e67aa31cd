"""Normals of clouds without them: PCA, outward orientation with and without a viewpoint."""

from __future__ import annotations

import numpy as np
import trimesh

from fgs.geometry.normals import (
    estimate_normals,
    estimate_oriented_normals,
    orient_consistent,
    orient_towards,
)
from fgs.geometry.sampling import sample_surface_poisson


def cloud(mesh, md=0.004, seed=0):
    return sample_surface_poisson(mesh.vertices, mesh.faces, md, np.random.default_rng(seed))


def test_pca_normals_on_a_plane_are_its_axis():
    rng = np.random.default_rng(0)
    pts = np.c_[rng.random((500, 2)), np.zeros(500)]
    n = estimate_normals(pts, 12)
    assert np.abs(n[:, 2]).min() > 0.999


def test_sphere_and_box_estimated_normals_point_outward():
    for mesh in (trimesh.creation.icosphere(4, 0.05), trimesh.creation.box((0.1, 0.06, 0.15))):
        pts, true = cloud(mesh)
        flipped = np.random.default_rng(1).choice([-1.0, 1.0], len(pts))[:, None] * true
        est, source = estimate_oriented_normals(pts, 20)
        assert source == "estimated-consistent"
        agree = np.einsum("ij,ij->i", est, true)
        assert (agree > 0.5).mean() > 0.99  # box edges blur a few PCA normals, none flip
        if mesh.is_watertight and len(mesh.faces) > 12:  # smooth: no 90° edge to cross blind
            again = orient_consistent(pts, flipped, 20)
            assert (np.einsum("ij,ij->i", again, true) > 0).all()


def test_concave_surface_keeps_outward_normals_inside_the_hole():
    ring = trimesh.creation.annulus(0.02, 0.05, 0.06)  # the inner wall faces the axis
    pts, true = cloud(ring)
    est, _ = estimate_oriented_normals(pts, 20)
    assert (np.einsum("ij,ij->i", est, true) > 0.5).mean() > 0.99


def test_orientation_towards_a_viewpoint():
    pts, true = cloud(trimesh.creation.icosphere(3, 0.05), md=0.008)
    eye = np.array([0.0, 0.0, 1.0])
    visible = (eye - pts) @ np.array([0, 0, 1.0]) > 0
    est, source = estimate_oriented_normals(pts, 15, viewpoint=eye)
    assert source == "estimated-viewpoint"
    assert (np.einsum("ij,ij->i", est, eye - pts) >= 0).all()
    facing = np.einsum("ij,ij->i", true, eye - pts) > 0.2
    assert (np.einsum("ij,ij->i", est[facing & visible], true[facing & visible]) > 0.9).all()
    assert np.array_equal(orient_towards(pts, -true, eye)[facing], true[facing])


def test_rotation_invariance_of_orientation():
    from fgs.geometry.transforms import rot_axis_angle

    pts, _ = cloud(trimesh.creation.box((0.1, 0.06, 0.15)))
    rot = rot_axis_angle(np.array([1.0, 2.0, -0.5]), np.array(0.7))
    a, _ = estimate_oriented_normals(pts, 20)
    b, _ = estimate_oriented_normals(pts @ rot.T + 1.0, 20)
    assert (np.einsum("ij,ij->i", a @ rot.T, b) > 0.99).mean() > 0.999
