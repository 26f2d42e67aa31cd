"""fgs batch on a LocalCluster of 2 workers: 3 small generated objects, one of them corrupt."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import trimesh

from fgs.artifacts import batch as batch_art
from fgs.artifacts import grasps
from fgs.batch.objects import expand_objects
from fgs.batch.runner import open_client, run_batch
from fgs.cli import main
from fgs.config import load_config, replace_section

# Tiny settings: a small reach set, few short runs. They make a run fast, not grasps good.
SETS = ("reach.samples=3000", "plan.max_rounds=3", "plan.maxiter=20", "realize.descent_iters=5",
        "batch.sizes=[r2]")


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    d = tmp_path_factory.mktemp("objects")
    trimesh.creation.box(extents=(0.06, 0.06, 0.1)).export(d / "box.stl")
    # A URDF whose mesh is in cm: the batch must read its scale (0.01) to get a 7 cm cylinder.
    (d / "can").mkdir()
    trimesh.creation.cylinder(radius=3.5, height=10.0).export(d / "can" / "can.obj")
    (d / "can" / "can.urdf").write_text(
        '<robot name="can"><link name="can"><collision><geometry>'
        '<mesh filename="can.obj" scale="0.01 0.01 0.01"/></geometry></collision></link></robot>')
    (d / "broken.stl").write_text("solid broken\nthis is not a facet\n")
    return d


def test_batch_on_two_workers_isolates_a_corrupt_file_and_resumes(objects, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["batch", str(objects / "box.stl"), str(objects / "can"), str(objects / "broken.stl"),
            "-o", str(out), "--runs", "2", "--workers", "2"]
    for s in SETS:
        argv += ["--set", s]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "failed: broken r2:" in err and "broken.stl" in err

    rows = list(csv.DictReader((out / "summary.csv").read_text().splitlines()))
    assert [(r["object"], r["status"]) for r in rows] == [("box", "ok"), ("can", "ok"),
                                                          ("broken", "failed")]
    bad = rows[2]
    assert bad["error"].startswith("extract: ") and "broken.stl" in bad["error"]
    assert "\n" not in bad["error"] and bad["units"] == "" and bad["stages_run"] == "0"
    for r in rows[:2]:
        assert int(r["stages_run"]) == 4 and float(r["units"]) > 0
        assert 0 <= float(r["stable_pct"]) <= 100 and float(r["rounds"]) >= 1
        assert float(r["peak_rss_mb"]) > 50
        g, prov = grasps.read(out / r["object"] / "r2" / "grasps.h5")
        assert len(g.runs) == 2 and prov.stage == "realize"
    # The URDF's scale reached the pipeline: the can's cloud spans its 7 cm diameter, not 7 m.
    can, _ = grasps.read(out / "can" / "r2" / "grasps.h5")
    assert 0.03 < can.torque_scale < 0.1
    assert not list(out.rglob("*.tmp")) and not (out / "broken").exists()

    first, prov = batch_art.read(out / "summary.h5")
    assert prov.stage == "batch" and first.meta["workers"] == 2
    assert first.meta["reach_ran"] and first.stages_run == 1 + 2 * 4

    # A second run finds every artifact fresh: no stage executes, the summary is the same.
    cfg = load_config(None, SETS)
    cfg = replace_section(cfg, "plan", runs=2)
    items = expand_objects(cfg, [str(objects / "box.stl"), str(objects / "can"),
                                 str(objects / "broken.stl")])
    seen = []
    with open_client(cfg, workers=2) as client:
        again = run_batch(client, cfg, items, out, progress=lambda *a: seen.append(a))
        assert again.stages_run == 0
        assert [r["stages_run"] for r in again.rows] == [0, 0, 0]
        for a, b in zip(first.rows, again.rows, strict=True):
            for col in ("object", "status", "error"):
                assert a[col] == b[col]
            for col in ("units", "stable_pct", "rounds"):
                np.testing.assert_equal(a[col], b[col])
        assert seen[-1][:3] == (3, 1, 3)
        # More runs change only the plan configuration: plan and realize rerun, the rest is fresh.
        more = replace_section(cfg, "plan", runs=3)
        third = run_batch(client, more, items, out)
    assert [r["stages_run"] for r in third.rows] == [2, 2, 0] and third.stages_run == 4


def test_batch_with_every_object_bad_exits_3(tmp_path, capsys):
    bad = tmp_path / "bad.stl"
    bad.write_text("solid x\n")
    argv = ["batch", str(bad), str(tmp_path / "missing.ply"), "-o", str(tmp_path / "o"),
            "--workers", "1"]
    for s in SETS:
        argv += ["--set", s]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "missing.ply" in err and err.strip().splitlines()[-1].startswith("fgs: error: every object")


def test_batch_refuses_workers_with_scheduler_and_bad_sizes(tmp_path, capsys):
    assert main(["batch", "x.stl", "-o", str(tmp_path), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert main(["batch", "x.stl", "-o", str(tmp_path), "--sizes", "r9"]) == 2
    err = capsys.readouterr().err
    assert "not both" in err and "r9" in err


def test_batch_on_an_existing_scheduler(objects, tmp_path, capsys):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None,
                      scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"}) as cluster:
        argv = ["batch", str(objects / "box.stl"), "-o", str(tmp_path / "o"), "--runs", "1",
                "--scheduler", cluster.scheduler_address]
        for s in SETS:
            argv += ["--set", s]
        assert main(argv) == 0
    s, _ = batch_art.read(tmp_path / "o" / "summary.h5")
    assert [r["status"] for r in s.rows] == ["ok"] and s.meta["workers"] == 1
    assert s.meta["scheduler"] == cluster.scheduler_address


def test_batch_on_a_missing_scheduler_is_one_line(tmp_path, capsys):
    assert main(["batch", "bunny", "-o", str(tmp_path), "--scheduler", "tcp://127.0.0.1:9",
                 "--set", "batch.connect_timeout_s=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("fgs: error: no Dask scheduler at tcp://127.0.0.1:9")
