"""Depth images as input: files, back-projection, scan borders, one-line errors, a round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from fgs.artifacts import fingertips
from fgs.artifacts import scan as scan_artifact
from fgs.cli import main
from fgs.errors import InputError
from fgs.sensor.camera import Intrinsics
from fgs.sensor.config import SensorConfig
from fgs.sensor.core import partial_scan
from fgs.sensor.depth import back_project, read_depth, read_intrinsics, write_depth_png


def run(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def box_scan():
    mesh = trimesh.creation.box((0.08, 0.06, 0.05))
    cfg = SensorConfig(noise_sigma=0.0005)
    return partial_scan(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg,
                        np.random.default_rng(0))


def test_depth_image_back_projects_to_the_scan(box_scan):
    rec = box_scan
    depth = rec.depth_image(0)
    assert depth.shape == (rec.intrinsics.height, rec.intrinsics.width)
    assert np.isfinite(depth).sum() == len(rec.points)
    points, pixel = back_project(depth, rec.intrinsics, rec.cam2obj[0])
    order = np.argsort(rec.pixel)
    assert np.array_equal(np.sort(pixel), rec.pixel[order])
    np.testing.assert_allclose(points[np.argsort(pixel)], rec.points[order], atol=1e-9)


def test_png_keeps_depth_to_half_a_millimetre(tmp_path, box_scan):
    depth = box_scan.depth_image(0)
    back = read_depth(write_depth_png(tmp_path / "d.png", depth))
    ok = np.isfinite(depth)
    assert np.array_equal(ok, np.isfinite(back))
    assert np.abs(back[ok] - depth[ok]).max() <= 0.0005 + 1e-12


def test_intrinsics_in_three_conventions(tmp_path):
    plain = {"width": 640, "height": 480, "fx": 525.0, "fy": 526.0, "cx": 319.5, "cy": 239.5}
    k = [[525.0, 0, 319.5], [0, 526.0, 239.5], [0, 0, 1]]
    o3d = {"width": 640, "height": 480, "intrinsic_matrix": np.array(k).T.ravel().tolist()}
    ros = {"width": 640, "height": 480, "K": np.array(k).ravel().tolist()}
    want = Intrinsics(640, 480, 525.0, 526.0, 319.5, 239.5)
    for i, data in enumerate((plain, o3d, ros)):
        (tmp_path / f"{i}.json").write_text(json.dumps(data))
        assert read_intrinsics(tmp_path / f"{i}.json") == want
    (tmp_path / "bad.json").write_text(json.dumps({"width": 640, "height": 480, "fx": 5}))
    with pytest.raises(InputError, match="lack 'fy'"):
        read_intrinsics(tmp_path / "bad.json")


@pytest.fixture()
def depth_files(tmp_path, box_scan, capsys):
    box = tmp_path / "box.stl"
    trimesh.creation.box((0.08, 0.06, 0.05)).export(box)
    code, _, err = run(["eval", "scan", str(box), "--partial", "-o", str(tmp_path / "view.png")],
                       capsys)
    assert code == 0, err
    return tmp_path


def test_extract_reads_a_depth_image_with_scan_borders(depth_files, capsys):
    d = depth_files
    out = d / "ft.h5"
    code, stdout, err = run(["extract", str(d / "view.png"), "--intrinsics",
                             str(d / "view.intrinsics.json"), "--extrinsics",
                             str(d / "view.pose.json"), "-o", str(out)], capsys)
    assert code == 0, err
    space, prov = fingertips.read(out)
    assert space.normals_source == "depth-image" and space.n_units > 10
    assert prov.object["source"] == "depth-image" and prov.input("intrinsics") is not None
    # Normals face the camera; the cloud lies on the box (object frame, from the extrinsics).
    eye = np.array(json.loads((d / "view.pose.json").read_text())["cam2obj"])[:3, 3]
    assert (np.einsum("ij,ij->i", space.normals, eye - space.points) > 0).all()
    assert (np.abs(space.points) <= np.array([0.04, 0.03, 0.025]) + 0.004).all()
    # A box has true borders only (no smooth silhouette), so nothing is waived for a border.
    assert space.support_counts()["scan-border"] <= space.n_units // 10


@pytest.mark.parametrize("case, expect", [
    ("size", "the intrinsics say"),
    ("no-intrinsics", "needs --intrinsics"),
    ("zero", "no valid pixel"),
    ("missing", "no such intrinsics file"),
    ("extrinsics-only", "--extrinsics needs --intrinsics"),
])
def test_bad_depth_input_is_one_line_exit_2(depth_files, capsys, case, expect):
    d = depth_files
    png, intr = d / "view.png", d / "view.intrinsics.json"
    args = ["extract", str(png), "--intrinsics", str(intr), "-o", str(d / "bad.h5")]
    if case == "size":
        data = json.loads(intr.read_text())
        data["width"] += 2
        (d / "wrong.json").write_text(json.dumps(data))
        args[3] = str(d / "wrong.json")
    elif case == "no-intrinsics":
        args = ["extract", str(png), "-o", str(d / "bad.h5")]
    elif case == "zero":
        write_depth_png(d / "zero.png", np.zeros((480, 640)))
        args[1] = str(d / "zero.png")
    elif case == "missing":
        args[3] = str(d / "nope.json")
    else:
        args = ["extract", str(png), "--extrinsics", str(d / "view.pose.json"), "-o",
                str(d / "bad.h5")]
    code, _, err = run(args, capsys)
    assert code == 2 and expect in err and len(err.strip().splitlines()) == 1, err
    assert not (d / "bad.h5").exists()


def test_scan_artifact_keeps_depth_jumps_and_pixels(tmp_path, box_scan, capsys):
    box = tmp_path / "box.stl"
    trimesh.creation.box((0.08, 0.06, 0.05)).export(box)
    assert run(["eval", "scan", str(box), "--partial", "-o", str(tmp_path / "s.h5")], capsys)[0] == 0
    rec, _ = scan_artifact.read(tmp_path / "s.h5")
    assert rec.pixel.shape == rec.depth_jump.shape == (len(rec.points),)
    assert (rec.depth_jump >= 0).all() and len(np.unique(rec.pixel)) == len(rec.pixel)


@pytest.mark.slow
def test_depth_image_round_trip_scan_extract_plan_realize(tmp_path, capsys):
    from fgs.artifacts.command import inspect_artifact
    from fgs.objects.milkbox import milk_box_mesh

    v, f = milk_box_mesh()
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "milk_box.stl")
    (tmp_path / "pipeline.yaml").write_text(
        "seed: 3\nobjects:\n  milk_box:\n    path: milk_box.stl\n"
        "reach:\n  samples: 5000\n  batch: 5000\n"
        "plan:\n  runs: 2\n  maxiter: 30\n  max_rounds: 4\n")
    cfg = ["--config", str(tmp_path / "pipeline.yaml")]
    d = str(tmp_path)
    steps = [
        ["eval", "scan", "milk_box", "--partial", "-o", f"{d}/view.png"],
        ["extract", f"{d}/view.png", "--intrinsics", f"{d}/view.intrinsics.json",
         "--extrinsics", f"{d}/view.pose.json", "-o", f"{d}/fingertips.h5"],
        ["hierarchy", f"{d}/fingertips.h5", "-o", f"{d}/hierarchy.h5"],
        ["reach", "-o", f"{d}/reach.h5"],
        ["plan", f"{d}/hierarchy.h5", f"{d}/reach.h5", "-o", f"{d}/plans.h5"],
        ["realize", f"{d}/plans.h5", "--mesh", f"{d}/milk_box.stl", "-o", f"{d}/grasps.h5"],
    ]
    for step in steps:
        code, _, err = run(step + cfg, capsys)
        assert code == 0, (step, err)
    grasps = inspect_artifact(tmp_path / "grasps.h5")
    assert grasps["runs"] == 2
    assert grasps["provenance"]["object"]["name"] == "milk_box"
    plans = inspect_artifact(tmp_path / "plans.h5")
    assert plans["provenance"]["object"]["source"] == "depth-image"
    # fgs plan found the view behind the cloud: the image's pixels, the camera's pose
    from fgs.artifacts import hierarchy as hierarchy_art
    from fgs.registry import depth_view_unseen
    from fgs.sensor.depth import read_depth, read_extrinsics

    _, h_prov = hierarchy_art.read(tmp_path / "hierarchy.h5")
    unseen = depth_view_unseen(h_prov, 0.005)
    depth = read_depth(tmp_path / "view.png")
    assert unseen is not None and unseen.depth.shape == (1, *depth.shape)
    cam2obj = read_extrinsics(tmp_path / "view.pose.json")
    np.testing.assert_allclose(unseen.obj2cam[0] @ cam2obj, np.eye(4), atol=1e-9)
    # a point 5 cm behind the observed surface on the optical axis is unseen, 5 cm before is not
    rows, cols = np.nonzero(np.isfinite(depth))
    r, c = rows[len(rows) // 2], cols[len(cols) // 2]
    ray = np.array([(c + 0.5 - unseen.cx) / unseen.fx, (r + 0.5 - unseen.cy) / unseen.fy, 1.0])
    pts = np.stack([ray * (depth[r, c] + 0.05), ray * (depth[r, c] - 0.05)])
    pts = np.c_[pts, np.ones(2)] @ cam2obj.T
    np.testing.assert_array_equal(unseen.inside(pts[:, :3]), [True, False])
    (tmp_path / "view.png").unlink()  # the image gone: no unseen test, and a logged note
    assert depth_view_unseen(h_prov, 0.005) is None


def test_depth_smoothing_matches_its_reference_and_keeps_steps():
    from fgs.extract.cloud import smooth_depth, smooth_depth_reference

    rng = np.random.default_rng(3)
    d = 0.7 + np.round(rng.normal(0, 0.001, (12, 15)) * 1000) / 1000  # whole millimetres
    d[:, 9:] += 0.05  # a step of 5 cm
    d[2, 3] = d[7, 11] = np.nan  # no return
    for radius in (0, 1, 2):
        fast = smooth_depth(d, radius, 0.003)
        np.testing.assert_allclose(fast, smooth_depth_reference(d, radius, 0.003), atol=1e-12)
        np.testing.assert_array_equal(np.isnan(fast), np.isnan(d))
    s = smooth_depth(d, 1, 0.003)
    # the step stays a step and the millimetre steps shrink
    assert np.nanmin(s[:, 9:]) - np.nanmax(s[:, :9]) > 0.04
    assert np.nanstd(s[:, :9]) < np.nanstd(d[:, :9])
