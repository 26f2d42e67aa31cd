"""fgs extract on the command line: a tiny run, the artifact, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import assert_one_line_error
from conftest import run_cli as run

from fgs.artifacts import fingertips


def test_extract_mesh_writes_artifact(tmp_path, box_stl, capsys):
    out = tmp_path / "ft.h5"
    code, stdout, err = run(["extract", str(box_stl), "-o", str(out), "--fingertip", "r1"], capsys)
    assert code == 0, err
    space, prov = fingertips.read(out)
    assert space.n_units > 20 and space.normals_source == "mesh"
    assert space.radius == pytest.approx(0.0115)
    assert prov.stage == "extract" and prov.input("object").path == str(box_stl.resolve())
    assert prov.object["name"] == "box" and "extract" in prov.config
    summary = fingertips.summary(out)
    assert summary["n_units"] == space.n_units
    assert summary["n_candidates"] == len(space.candidates)
    assert sum(summary["rejected"].values()) + space.n_units == len(space.candidates)
    code, stdout, _ = run(["inspect", str(out), "--json"], capsys)
    info = json.loads(stdout)
    assert info["kind"] == "fingertips" and info["n_points"] == len(space.points)


def test_a_round_handle_gets_ridge_units_by_the_fallback(tmp_path, capsys):
    # A 28 mm handle: its flat ends are too small for three contacts, and no disc rests on its
    # curved side, so without ridges no triple closes; the artifact records the fallback.
    mesh = tmp_path / "handle.stl"
    trimesh.creation.cylinder(0.014, 0.12, sections=96).export(mesh)
    out = tmp_path / "ft.h5"
    code, stdout, err = run(["extract", str(mesh), "-o", str(out)], capsys)
    assert code == 0, err
    assert "convex ridges added" in stdout
    space, _ = fingertips.read(out)
    assert space.ridge_fallback and space.n_units > 20
    code, stdout, err = run(["extract", str(mesh), "-o", str(tmp_path / "off.h5"),
                             "--set", "extract.strip_ridge=never"], capsys)
    assert code == 0, err
    off, _ = fingertips.read(tmp_path / "off.h5")
    assert not off.ridge_fallback and off.n_units < 0.2 * space.n_units


def test_extract_is_deterministic(tmp_path, box_stl, capsys):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for p in (a, b):
        assert run(["extract", str(box_stl), "-o", str(p), "--fingertip", "0.02"], capsys)[0] == 0
    sa, sb = fingertips.read(a)[0], fingertips.read(b)[0]
    assert np.array_equal(sa.points, sb.points)
    assert np.array_equal(sa.candidates, sb.candidates)
    assert np.array_equal(sa.unit_normals, sb.unit_normals)


def test_cloud_without_normals_gets_oriented_estimates(tmp_path, capsys):
    mesh = trimesh.creation.icosphere(4, 0.05)
    pts = np.asarray(mesh.sample(6000, seed=1))
    src = tmp_path / "ball.npy"
    np.save(src, pts)
    out = tmp_path / "ball.h5"
    code, _, err = run(["extract", str(src), "-o", str(out)], capsys)
    assert code == 0, err
    space = fingertips.read(out)[0]
    assert space.normals_source == "estimated-consistent"
    radial = space.points / np.linalg.norm(space.points, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, space.normals).min() > 0.9



def test_error_missing_file(tmp_path, capsys):
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(tmp_path / "nope.stl"), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "nope.stl")


def test_error_nan_points(tmp_path, capsys):
    pts = np.random.default_rng(0).random((100, 3))
    pts[7, 1] = np.nan
    src = tmp_path / "nan.npy"
    np.save(src, pts)
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(src), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "NaN")


def test_error_empty_cloud(tmp_path, capsys):
    src = tmp_path / "empty.xyz"
    src.write_text("")
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(src), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "no points")


def test_error_wrong_shape(tmp_path, capsys):
    src = tmp_path / "flat.npy"
    np.save(src, np.zeros((10, 2)))
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(src), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "shape")


def test_error_no_units(tmp_path, capsys):
    # A thin rod: every candidate's normals turn around the axis.
    rod = trimesh.creation.cylinder(0.002, 0.1, sections=32)
    pts, face = trimesh.sample.sample_surface(rod, 20000, seed=2)
    nrm = rod.face_normals[face]
    src = tmp_path / "rod.npy"
    np.save(src, np.hstack([pts, nrm]))
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(src), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "no fingertip units found", expected_code=3)
    assert code == 3 and "normal" in err


def test_error_unknown_fingertip(tmp_path, box_stl, capsys):
    out = tmp_path / "ft.h5"
    code, _, err = run(["extract", str(box_stl), "-o", str(out), "--fingertip", "r9"], capsys)
    assert_one_line_error(code, err, out, "r9")


def test_viewpoint_orients_estimated_normals(tmp_path, capsys):
    # The visible cap of a sphere, as a sensor at +z would see it.
    mesh = trimesh.creation.icosphere(4, 0.05)
    pts = np.asarray(mesh.sample(8000, seed=3))
    pts = pts[pts[:, 2] > 0.01]
    src = tmp_path / "cap.xyz"
    np.savetxt(src, pts)
    out = tmp_path / "cap.h5"
    code, _, err = run(["extract", str(src), "-o", str(out), "--viewpoint", "0,0,0.6"], capsys)
    assert code == 0, err
    space, prov = fingertips.read(out)
    assert space.normals_source == "estimated-viewpoint"
    assert prov.config["viewpoint"] == [0.0, 0.0, 0.6]
    radial = space.points / np.linalg.norm(space.points, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, space.normals).min() > 0.9
