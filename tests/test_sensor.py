"""The virtual depth sensor on shapes with known answers: a sphere and a box."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgs.errors import InputError
from fgs.sensor.camera import Intrinsics, full_scan_poses, look_at, orbit_pose, pixel_rays
from fgs.sensor.config import SensorConfig
from fgs.sensor.core import full_scan, mesh_centre, partial_scan, scan
from fgs.sensor.normals import pca_normal_reference, pca_normals

SIGMA = 0.0005
# A small image keeps the tests fast; 0.4 m and 60 deg still give ~1 mm pixel spacing.
CFG = SensorConfig(width=160, height=120, fov_deg=30.0, distance=0.4, noise_sigma=SIGMA,
                   views=6, elevation_deg=30.0)


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.fixture(scope="module")
def box():
    m = trimesh.creation.box(extents=(0.08, 0.06, 0.1))
    return m


def test_look_at_points_the_optical_axis_at_the_target():
    pose = look_at(np.array([1.0, 0, 0]), np.zeros(3), np.array([0, 0, 1.0]))
    np.testing.assert_allclose(pose[:3, 2], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 1], [0, 0, -1], atol=1e-12)  # image y is down
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)


def test_pixel_rays_span_the_field_of_view():
    cfg = SensorConfig(width=100, height=80, fov_deg=60.0)
    intr = Intrinsics.from_config(cfg)
    _, d = pixel_rays(intr, np.eye(4))
    half = np.degrees(np.arctan2(np.abs(d[:, 0]), d[:, 2])).max()
    assert half == pytest.approx(30.0, abs=0.5)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)


def test_full_scan_poses_alternate_elevation_and_keep_distance():
    poses = full_scan_poses(np.array([0.1, 0, 0]), CFG)
    eyes = poses[:, :3, 3] - [0.1, 0, 0]
    np.testing.assert_allclose(np.linalg.norm(eyes, axis=1), CFG.distance)
    assert (np.sign(eyes[:, 2]) == [1, -1, 1, -1, 1, -1]).all()


def test_sphere_points_lie_on_the_surface_within_noise(sphere):
    v, f = sphere
    s = full_scan(v, f, CFG, np.random.default_rng(1))
    assert len(s.points) > 5000
    radial = np.linalg.norm(s.points, axis=1) - 0.05
    assert np.abs(radial).max() < 6 * SIGMA
    np.testing.assert_allclose(np.linalg.norm(s.surface_points, axis=1), 0.05, atol=2e-5)
    # A complete scan: every octant of the sphere is observed.
    octant = (s.points > 0).astype(int) @ [1, 2, 4]
    assert set(octant) == set(range(8))


def test_noise_sigma_is_recovered_along_the_viewing_ray(sphere):
    v, f = sphere
    s = full_scan(v, f, CFG, np.random.default_rng(2))
    eye = s.cam2obj[s.view, :3, 3]
    d = s.points - eye
    rng_noisy = np.linalg.norm(d, axis=1)
    u = d / rng_noisy[:, None]
    # The exact sphere's first intersection along the same ray, independent of the mesh.
    b = np.einsum("ij,ij->i", u, eye)
    t_true = -b - np.sqrt(b**2 - (np.einsum("ij,ij->i", eye, eye) - 0.05**2))
    residual = rng_noisy - t_true
    assert abs(residual.mean()) < 0.1 * SIGMA
    assert residual.std() == pytest.approx(SIGMA, rel=0.05)


def test_sphere_normals_are_outward_radial(sphere):
    v, f = sphere
    s = full_scan(v, f, CFG, np.random.default_rng(3))
    radial = s.points / np.linalg.norm(s.points, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", radial, s.normals)
    assert (cos > 0).all()
    assert np.median(cos) > 0.98


def test_single_view_of_a_box_sees_no_hidden_face(box):
    cfg = dataclasses.replace(CFG, elevation_deg=35.0, partial_azimuth_deg=30.0)
    s = partial_scan(box.vertices, box.faces, cfg, np.random.default_rng(4))
    eye = s.cam2obj[0, :3, 3]
    fn = box.face_normals[s.triangles]
    centres = box.triangles_center[s.triangles]
    # Every return comes from a triangle that faces the camera ...
    assert (np.einsum("ij,ij->i", fn, eye - centres) > 0).all()
    # ... exactly the three faces turned towards it; the -x, -y, -z faces give nothing.
    visible = {tuple(np.round(n).astype(int)) for n in fn}
    assert visible == {(1, 0, 0), (0, 1, 0), (0, 0, 1)}
    # Normals agree with the true face normals (outward) on the flat faces.
    assert np.median(np.einsum("ij,ij->i", fn, s.normals)) > 0.98


def test_box_faces_recover_sigma_from_plane_residuals(box):
    cfg = dataclasses.replace(CFG, noise_sigma=0.001, elevation_deg=0.0, partial_azimuth_deg=0.0)
    s = partial_scan(box.vertices, box.faces, cfg, np.random.default_rng(5))
    # Looking straight at the +x face: the noise along the ray is almost all along x.
    on_face = box.face_normals[s.triangles][:, 0] > 0.99
    residual = s.points[on_face, 0] - box.extents[0] / 2
    cos = np.abs((s.points[on_face] - s.cam2obj[0, :3, 3]) @ [1, 0, 0]) / np.linalg.norm(
        s.points[on_face] - s.cam2obj[0, :3, 3], axis=1)
    assert (residual / cos).std() == pytest.approx(0.001, rel=0.05)


def test_grazing_rays_return_nothing(box):
    # Looking along the x face's plane at 85 deg incidence with an 80 deg cut-off.
    cfg = dataclasses.replace(CFG, noise_sigma=0.0, max_incidence_deg=80.0)
    pose = orbit_pose(np.zeros(3), cfg, azimuth_deg=85.0, elevation_deg=0.0)
    s = scan(box.vertices, box.faces, cfg, np.random.default_rng(0), pose[None])
    assert not (box.face_normals[s.triangles][:, 0] > 0.99).any()
    assert len(s.points) > 100  # the +y face, seen at 5 deg, is there


def test_pca_normals_match_the_scalar_reference():
    rng = np.random.default_rng(6)
    pts = rng.normal(size=(300, 3)) * [0.05, 0.03, 0.002]
    fast = pca_normals(pts, 12)
    for i in (0, 17, 150, 299):
        ref = pca_normal_reference(pts, i, 12)
        assert abs(fast[i] @ ref) == pytest.approx(1.0, abs=1e-9)


def test_scan_is_deterministic_given_the_generator(sphere):
    v, f = sphere
    a = full_scan(v, f, CFG, np.random.default_rng(9))
    b = full_scan(v, f, CFG, np.random.default_rng(9))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.normals, b.normals)
    c = full_scan(v, f, CFG, np.random.default_rng(10))
    assert not np.array_equal(a.points, c.points)


def test_scan_is_equivariant_under_translation(sphere):
    v, f = sphere
    shift = np.array([0.3, -0.2, 0.1])
    cfg = dataclasses.replace(CFG, noise_sigma=0.0)
    a = full_scan(v, f, cfg, np.random.default_rng(0))
    b = full_scan(v + shift, f, cfg, np.random.default_rng(0))
    np.testing.assert_allclose(mesh_centre(v + shift), mesh_centre(v) + shift)
    assert len(a.points) == pytest.approx(len(b.points), rel=0.01)
    np.testing.assert_allclose(np.linalg.norm(b.points - shift, axis=1), 0.05, atol=5e-5)


def test_a_cloud_is_refused():
    with pytest.raises(InputError, match="triangle mesh"):
        scan(np.zeros((3, 3)), np.zeros((0, 3), int), CFG, np.random.default_rng(0))


def test_fgs_eval_scan_writes_a_cloud_extract_reads(tmp_path):
    from fgs.cli import main
    from fgs.objects.load import load_object

    box = trimesh.creation.box(extents=(0.07, 0.07, 0.12))
    mesh = tmp_path / "box.stl"
    box.export(mesh)
    sets = ["--set", "sensor.width=120", "--set", "sensor.height=90", "--set", "sensor.views=4"]
    assert main(["eval", "scan", str(mesh), "-o", str(tmp_path / "box.npy"), *sets]) == 0
    geom = load_object(tmp_path / "box.npy")
    assert len(geom.points) > 1000 and geom.normals is not None
    assert main(["eval", "scan", str(mesh), "--partial", "-o", str(tmp_path / "box.h5"), *sets]) == 0
    from fgs.artifacts import scan as artifact

    record, prov = artifact.read(tmp_path / "box.h5")
    assert record.n_views == 1 and prov.stage == "sensor"
    np.testing.assert_allclose(np.linalg.norm(record.normals, axis=1), 1.0)
    assert main(["eval", "scan", str(mesh), "-o", str(tmp_path / "box.obj"), *sets]) == 2
