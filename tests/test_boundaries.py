"""Each input a new user or a fuzzer tried (issue 13), on the command line: exact exit code, one
line, nothing written. 2 = refused input, 3 = no result, 130 = interrupted; never a traceback."""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import trimesh
from conftest import assert_one_line_error, run_cli

from fgs.objects.load import load_object

# --- objects ------------------------------------------------------------------------------


def _npy_bytes(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _huge_header() -> bytes:
    raw = _npy_bytes(np.zeros((100, 3)))
    return raw.replace(b"(100, 3), }", b"(99999999999, 3), }")


def _npz_as_npy() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, a=np.zeros((10, 3)))
    return buf.getvalue()


BAD_CLOUDS = {
    "strings.npy": (_npy_bytes(np.array([["a", "b", "c"]])), "expected real numbers"),
    "bytes.npy": (_npy_bytes(np.array([[b"a", b"b", b"c"]])), "expected real numbers"),
    "structured.npy": (_npy_bytes(np.zeros(4, dtype="f8,f8,f8")), "expected real numbers"),
    "npz.npy": (_npz_as_npy(), "not a single .npy array"),
    "huge.npy": (_huge_header(), "not a readable .npy"),
    "empty.npy": (b"", "is empty"),
    "far.npy": (_npy_bytes(np.random.default_rng(0).normal(size=(50, 3)) * 1e300), "from the origin"),
    "nan_vertices.obj": (b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n", "NaN"),
    "inf_vertices.obj": (b"v 0 0 0\nv 1 0 inf\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n", "NaN or inf"),
    "face_zero.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 0 1 2\nf 1 2 3\n", "face index 0"),
    "face_beyond.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "face index 9"),
    "negative_face.ply": (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                          b"property float y\nproperty float z\nelement face 2\n"
                          b"property list uchar int vertex_indices\nend_header\n"
                          b"0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 -1 3\n", "face indices"),
}


@pytest.mark.parametrize("name", sorted(BAD_CLOUDS))
def test_bad_object_files_are_refused(tmp_path, capsys, name):
    content, needle = BAD_CLOUDS[name]
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", path, "-o", out], capsys)
    assert_one_line_error(code, err, out, needle)


def test_a_fifo_is_refused_at_once(tmp_path, capsys):
    fifo = tmp_path / "cloud.ply"
    os.mkfifo(fifo)
    out = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", fifo, "-o", out], capsys)
    assert_one_line_error(code, err, out, "not a regular file")


@pytest.mark.parametrize("writer", ["open3d", "trimesh"])
@pytest.mark.parametrize("ascii_", [True, False])
def test_ascii_and_binary_ply_clouds_load_with_their_normals(tmp_path, writer, ascii_):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(200, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True) * 20  # a 5 cm sphere
    path = tmp_path / "cloud.ply"
    if writer == "open3d":
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pc.normals = o3d.utility.Vector3dVector(pts * 20)
        assert o3d.io.write_point_cloud(str(path), pc, write_ascii=ascii_)
    else:
        path.write_bytes(trimesh.PointCloud(pts).export(file_type="ply", encoding=(
            "ascii" if ascii_ else "binary")))
    geom = load_object(path)
    np.testing.assert_allclose(geom.points, pts, atol=1e-6)
    if writer == "open3d":
        np.testing.assert_allclose(geom.normals, pts * 20, atol=1e-6)


@pytest.mark.parametrize("viewpoint", ["nan,nan,nan", "inf,0,0", "1,2", "a,b,c"])
def test_bad_viewpoint_is_refused(tmp_path, capsys, viewpoint):
    cloud = tmp_path / "c.xyz"
    np.savetxt(cloud, np.random.default_rng(0).normal(size=(100, 3)) * 0.05)
    out = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", cloud, "-o", out, "--viewpoint", viewpoint], capsys)
    assert code == 2 and "--viewpoint" in err and not out.exists()


def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path, capsys, box_stl):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker / "ft.h5", tmp_path / ("x" * 300 + ".h5")):
        code, _, err = run_cli(["extract", box_stl, "-o", out], capsys)
        assert code == 2 and err.startswith("fgs: error: output") and err.count("\n") == 1
    good = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", box_stl, "-o", good, "--record", blocker / "x.rrd"], capsys)
    assert_one_line_error(code, err, good, "recording")


# --- configuration ------------------------------------------------------------------------

BAD_SETTINGS = [
    ("seed=" + "9" * 23, "too large"),
    ("seed=" + "9" * 5000, "longer than"),
    ("extract.sample_points_per_disc=.inf", "finite"),
    ("hierarchy.alpha=.inf", "finite"),
    ("quality.friction=.inf", "finite"),
    ("quality.friction=.nan", "finite"),
    ("plan.maxiter=1e9", "out of range"),
    ("realize.close_step_deg=1e-9", "out of range"),
    ("reach.samples=1e12", "out of range"),
]


@pytest.mark.parametrize("setting,needle", BAD_SETTINGS)
def test_bad_overrides_are_refused(tmp_path, capsys, box_stl, setting, needle):
    out = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", box_stl, "-o", out, "--set", setting], capsys)
    assert_one_line_error(code, err, out, needle)


@pytest.mark.parametrize("content,needle", [
    (b"\xff\xfe seed: 1\n", "not UTF-8"),
    (b"seed: " + b"[" * 5000 + b"]" * 5000 + b"\n", "pipeline.yaml"),
])
def test_bad_config_files_are_refused(tmp_path, capsys, box_stl, content, needle):
    cfg = tmp_path / "pipeline.yaml"
    cfg.write_bytes(content)
    out = tmp_path / "ft.h5"
    code, _, err = run_cli(["extract", box_stl, "-o", out, "--config", cfg], capsys)
    assert_one_line_error(code, err, out, needle)


def test_runs_with_twenty_digits_is_refused(tmp_path, capsys, tiny_pipeline):
    out = tmp_path / "p.h5"
    code, _, err = run_cli(["plan", tiny_pipeline / "hierarchy.h5", tiny_pipeline / "reach.h5",
                            "-o", out, "--runs", "9" * 20], capsys)
    assert_one_line_error(code, err, out, "plan.runs")


# --- artifacts ----------------------------------------------------------------------------


def _damage(src, dst, edit):
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        edit(f)
    return dst


def _set_attr(name, value):
    def edit(f):
        f.attrs[name] = value
    return edit


def _del_attr(name):
    def edit(f):
        del f.attrs[name]
    return edit


def _replace(name, value):
    def edit(f):
        del f[name]
        f[name] = value
    return edit


FINGERTIP_DAMAGE = {
    "config not JSON": (_set_attr("config", "{oops"), "config is not valid JSON"),
    "inputs not JSON": (_set_attr("inputs", "[{"), "inputs is not valid JSON"),
    "schema_version abc": (_set_attr("schema_version", "abc"), "schema_version"),
    "schema_version array": (_set_attr("schema_version", np.array([1, 2])), "schema_version"),
    "schema_version 1.5": (_set_attr("schema_version", 1.5), "schema_version"),
    "no radius": (_del_attr("radius"), "radius"),
    "no object_radius": (_del_attr("object_radius"), "object_radius"),
    "points as a string": (_replace("cloud/points", "nope"), "cloud/points"),
    "points of the wrong shape": (_replace("cloud/points", np.zeros((5, 2))), "cloud/points"),
    "NaN points": (_replace("cloud/points", np.full((5, 3), np.nan)), "cloud/points"),
}


@pytest.mark.parametrize("case", sorted(FINGERTIP_DAMAGE))
def test_damaged_fingertips_are_refused(tmp_path, capsys, box_fingertips, case):
    edit, needle = FINGERTIP_DAMAGE[case]
    bad = _damage(box_fingertips[1], tmp_path / "ft.h5", edit)
    out = tmp_path / "h.h5"
    code, _, err = run_cli(["hierarchy", bad, "-o", out], capsys)
    assert_one_line_error(code, err, out, needle)


def _members(value):
    def edit(f):
        arr = f["levels/1/members"][()]
        arr[0] = value
        f["levels/1/members"][...] = arr
    return edit


HIERARCHY_DAMAGE = {
    "NaN cloud": (_replace("cloud/points", np.full((10, 3), np.nan)), "cloud/points"),
    "member 1e9": (_members(10**9), "members"),
    "member -5": (_members(-5), "members"),
    "no n_levels": (_del_attr("n_levels"), "n_levels"),
    "no alpha": (_del_attr("alpha"), "alpha"),
}


@pytest.mark.parametrize("case", sorted(HIERARCHY_DAMAGE))
def test_damaged_hierarchies_are_refused_by_plan(tmp_path, capsys, tiny_pipeline, case):
    edit, needle = HIERARCHY_DAMAGE[case]
    bad = _damage(tiny_pipeline / "hierarchy.h5", tmp_path / "h.h5", edit)
    out = tmp_path / "p.h5"
    code, _, err = run_cli(["plan", bad, tiny_pipeline / "reach.h5", "-o", out, "--runs", "1"],
                           capsys)
    assert_one_line_error(code, err, out, needle)


def test_a_nan_palm_pose_is_refused_by_realize(tmp_path, capsys, tiny_pipeline):
    def edit(f):
        arr = f["rounds/palm2obj"][()]
        arr[0, 0, 3] = np.nan
        f["rounds/palm2obj"][...] = arr

    bad = _damage(tiny_pipeline / "plans.h5", tmp_path / "p.h5", edit)
    out = tmp_path / "g.h5"
    code, _, err = run_cli(["realize", bad, "-o", out, "--mesh", tiny_pipeline / "box.stl"],
                           capsys)
    assert_one_line_error(code, err, out, "palm2obj")


def test_inspect_json_is_strict_when_no_run_succeeded(capsys, tiny_pipeline):
    code, out, _ = run_cli(["inspect", tiny_pipeline / "plans.h5", "--json"], capsys)
    assert code == 0

    def refuse(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    info = json.loads(out, parse_constant=refuse)
    assert info["kind"] == "plans"
    if info["success_rate"] == 0:
        assert info["rounds_mean"] is None


def test_two_units_are_no_result(tmp_path, capsys, tiny_pipeline):
    from fgs.artifacts import hierarchy as hierarchy_art
    from fgs.hierarchy.config import HierarchyConfig
    from fgs.hierarchy.core import build_hierarchy
    from fgs.provenance import Provenance

    pts = np.array([[0.0, 0, 0], [0.05, 0, 0]])
    nrm = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    tree = build_hierarchy(pts, nrm, pts.mean(0), 0.025, HierarchyConfig())
    hier = hierarchy_art.write(tmp_path / "h.h5", tree, Provenance(stage="hierarchy"), (pts, nrm),
                               0.0115, "r1")
    out = tmp_path / "p.h5"
    code, _, err = run_cli(["plan", hier, tiny_pipeline / "reach.h5", "-o", out], capsys)
    assert_one_line_error(code, err, out, "at least 3", expected_code=3)


# --- interruption and internal errors -----------------------------------------------------


def test_sigterm_exits_130_and_leaves_nothing(tmp_path):
    out = tmp_path / "reach.h5"
    proc = subprocess.Popen([sys.executable, "-m", "fgs.cli", "reach", "-o", str(out),
                             "--samples", "2000000", "--set", "reach.batch=4096"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip() == "fgs: interrupted"
    assert list(tmp_path.iterdir()) == []


def test_an_internal_error_is_one_line_exit_4(monkeypatch, capsys, box_stl, tmp_path):
    import fgs.extract.pipeline as pipeline

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(pipeline, "run_extract", broken)
    code, _, err = run_cli(["extract", box_stl, "-o", tmp_path / "ft.h5"], capsys)
    assert code == 4 and err.count("\n") == 1 and "internal error: ZeroDivisionError" in err
    code, _, err = run_cli(["extract", box_stl, "-o", tmp_path / "ft.h5", "-v"], capsys)
    assert code == 4 and "Traceback" in err
