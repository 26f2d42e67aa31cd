"""``fgs plan`` end to end on tiny artifacts: the plans artifact, its summary, one-line errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh
from conftest import rrd_entities

from fgs.artifacts import hierarchy as hierarchy_art
from fgs.artifacts import plans as plans_art
from fgs.artifacts import reach as reach_art
from fgs.artifacts.core import InputRef, Provenance
from fgs.cli import main
from fgs.hand import load_hand
from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy
from fgs.reach.config import ReachConfig
from fgs.reach.core import build_reach_set

TINY = ["--set", "plan.maxiter=15", "--set", "plan.max_rounds=3"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    upstream = d / "fingertips.h5"
    upstream.write_bytes(b"stand-in for the fingertips artifact")
    mesh = trimesh.creation.box(extents=(0.07, 0.07, 0.195))
    pts, faces = trimesh.sample.sample_surface_even(mesh, 2000, seed=1)
    nrm = mesh.face_normals[faces]
    c = pts.mean(0)
    radius = float(np.linalg.norm(pts - c, axis=1).max())
    tree = build_hierarchy(pts[::10], nrm[::10], c, radius, HierarchyConfig())
    h_prov = Provenance(stage="hierarchy", inputs=(InputRef.of("fingertips", upstream),),
                        object={"name": "box", "path": "", "sha256": "", "scale": 1.0})
    hier = hierarchy_art.write(d / "hierarchy.h5", tree, h_prov, (pts, nrm), 0.0115, "r1")
    rs = build_reach_set(load_hand("barrett_bh8_282"), ReachConfig(samples=20_000, pinch_rounds=0,
                                                                   batch=20_000),
                         np.random.default_rng(0))
    reach = reach_art.write(d / "reach.h5", rs, Provenance(stage="reach", seed=7))
    return d, hier, reach, upstream


def test_plan_writes_an_artifact_that_reads_back(files, tmp_path, capsys):
    _, hier, reach, _ = files
    out = tmp_path / "plans.h5"
    assert main(["plan", str(hier), str(reach), "-o", str(out), "--runs", "3", *TINY]) == 0
    result, prov = plans_art.read(out)
    # the summary names every hypothesis the checks judged, as plans.h5 sums them
    judged = plans_art.summary(out)["hypotheses_checked"]
    line = next(x for x in capsys.readouterr().out.splitlines() if "hypotheses judged" in x)
    assert re.search(r"hypotheses judged\W+(\d+) \(", line).group(1) == str(sum(judged.values()))
    assert all(f"{k} {v}" in line for k, v in judged.items() if v)
    assert prov.stage == "plan" and prov.object["name"] == "box"
    assert {ref.role for ref in prov.inputs} == {"hierarchy", "reach"}
    assert set(prov.config) == {"plan", "quality"} and prov.config["plan"]["maxiter"] == 15
    assert len(result.runs) == 3 and result.method == "multilevel"
    for run in result.runs:
        assert 1 <= len(run.rounds) <= 3
        assert len(run.trace_theta) == len(run.rounds) * (4 * 16)
        assert run.success == (run.rounds[-1].reason == "")
        for h in run.rounds:
            assert h.contacts.shape == (3, 3) and h.palm2obj.shape == (4, 4)
            assert h.joints.shape == (8,) and h.time_s > 0
    info = plans_art.summary(out)
    for key in ("runs", "success_rate", "rounds_mean", "time_per_round_s"):
        assert key in info
    assert info["runs"] == 3
    assert info["success_rate"] == pytest.approx(result.success_rate)


def test_record_writes_a_rerun_file(files, tmp_path):
    _, hier, reach, _ = files
    rrd = tmp_path / "plan.rrd"
    assert main(["plan", str(hier), str(reach), "-o", str(tmp_path / "p.h5"), "--runs", "1",
                 "--record", str(rrd), *TINY]) == 0
    found = rrd_entities(rrd)
    assert {"/plan/cloud", "/plan/run_0/contacts", "/plan/run_0/final",
            "/curves/run_0/theta", "/curves/run_0/q", "/curves/run_0/r"} <= found, found
    assert "/plan/run_1/contacts" not in found  # one run asked, one run drawn


def test_same_seed_same_artifact_content(files, tmp_path):
    _, hier, reach, _ = files
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for out in (a, b):
        assert main(["plan", str(hier), str(reach), "-o", str(out), "--runs", "2",
                     "--method", "random", *TINY]) == 0
    ra, _ = plans_art.read(a)
    rb, _ = plans_art.read(b)
    for x, y in zip(ra.runs, rb.runs, strict=True):
        np.testing.assert_array_equal(x.trace_theta, y.trace_theta)
        assert [h.units.tolist() for h in x.rounds] == [h.units.tolist() for h in y.rounds]


def test_swapped_inputs_are_a_one_line_error(files, tmp_path, capsys):
    _, hier, reach, _ = files
    out = tmp_path / "plans.h5"
    assert main(["plan", str(reach), str(hier), "-o", str(out), *TINY]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fgs: error:") and "'hierarchy'" in err and "\n" not in err
    assert not out.exists()


def test_stale_hierarchy_is_refused(files, tmp_path, capsys):
    d, hier, reach, upstream = files
    original = upstream.read_bytes()
    try:
        upstream.write_bytes(b"changed since the hierarchy was built")
        assert main(["plan", str(hier), str(reach), "-o", str(tmp_path / "p.h5"), *TINY]) == 2
        assert "stale" in capsys.readouterr().err
    finally:
        upstream.write_bytes(original)


def test_missing_file_is_a_one_line_error(files, tmp_path, capsys):
    _, _, reach, _ = files
    assert main(["plan", str(tmp_path / "nope.h5"), str(reach), "-o",
                 str(tmp_path / "p.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err
