"""``fgs realize``: object resolution (mesh identity), and the command end to end."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import trimesh
from conftest import rrd_entities

from fgs.artifacts.core import file_sha256
from fgs.config import load_config
from fgs.errors import InputError
from fgs.realize.pipeline import load_mesh, resolve_mesh


@pytest.fixture
def meshes(tmp_path):
    a = tmp_path / "box.stl"
    b = tmp_path / "other.stl"
    trimesh.creation.box((0.06, 0.19, 0.03)).export(a)
    trimesh.creation.box((0.05, 0.19, 0.03)).export(b)
    return a, b


def _planned(path):
    return {"name": "box", "path": str(path), "sha256": file_sha256(path), "scale": 1.0}


def test_object_found_from_the_plans_provenance(meshes):
    a, _ = meshes
    src = resolve_mesh(load_config(), _planned(a), None, None)
    assert src.path == a and src.name == "box"
    assert load_mesh(src).is_mesh


def test_a_copy_of_the_planned_mesh_is_accepted(meshes, tmp_path):
    a, _ = meshes
    copy = tmp_path / "copy.stl"
    shutil.copy(a, copy)
    assert resolve_mesh(load_config(), _planned(a), None, copy).path == copy.resolve()


def test_mismatched_mesh_is_refused(meshes):
    a, b = meshes
    with pytest.raises(InputError, match="is not the planned object box") as info:
        resolve_mesh(load_config(), _planned(a), None, b)
    assert "\n" not in str(info.value)


def test_mismatched_catalogue_object_is_refused(meshes, tmp_path):
    from fgs.objects.fetch import fetch_all

    a, _ = meshes
    # A catalogue of its own, with the generated milk box: no download, no skip in CI.
    fetch_all(tmp_path / "objects", names=("milk_box",))
    (tmp_path / "pipeline.yaml").write_text("objects:\n  milk_box:\n    path: objects/milk_box.stl\n")
    cfg = load_config(tmp_path / "pipeline.yaml")
    with pytest.raises(InputError, match="is not the planned object"):
        resolve_mesh(cfg, _planned(a), "milk_box", None)


def test_missing_planned_file_and_cloud_are_refused(meshes, tmp_path):
    a, _ = meshes
    planned = _planned(a)
    planned["path"] = str(tmp_path / "gone.stl")
    with pytest.raises(InputError, match="missing"):
        resolve_mesh(load_config(), planned, None, None)
    cloud = tmp_path / "cloud.xyz"
    np.savetxt(cloud, np.random.default_rng(0).normal(size=(50, 3)))
    src = resolve_mesh(load_config(), {"name": "c", "path": str(cloud)}, None, None)
    with pytest.raises(InputError, match="point cloud"):
        load_mesh(src)


@pytest.mark.parametrize("source", ["cloud", "depth-image"])
def test_a_scan_is_realized_on_the_mesh_given(meshes, tmp_path, source):
    """Plans of a scan (a cloud or a depth image) name the scan's file; --mesh gives the truth,
    whatever its content. Without --mesh the scan itself is refused as not a mesh."""
    a, _ = meshes
    cloud = tmp_path / "scan.xyz"
    np.savetxt(cloud, np.random.default_rng(1).normal(size=(50, 3)))
    planned = {**_planned(cloud), "source": source}
    assert resolve_mesh(load_config(), planned, None, a).path == a.resolve()
    with pytest.raises(InputError, match="point cloud"):
        load_mesh(resolve_mesh(load_config(), planned, None, None))


def test_extract_marks_a_cloud_as_a_scan(tmp_path):
    from fgs.extract.pipeline import run_extract

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    cloud = tmp_path / "ball.npy"
    np.save(cloud, np.hstack([sphere.vertices, sphere.vertex_normals]))
    mesh = tmp_path / "ball.stl"
    sphere.export(mesh)
    _, prov = run_extract(load_config(), str(cloud), 0.0115, "r1")
    assert prov.object["source"] == "cloud"
    _, prov = run_extract(load_config(), str(mesh), 0.0115, "r1")
    assert "source" not in prov.object


def _plans_file(tmp_path, mesh_path, cases, reach=None):
    """A plans.h5 whose runs each have one failed and one passing round (the synthetic cases)."""
    from fgs.artifacts import plans
    from fgs.artifacts.core import Provenance
    from fgs.plan.core import Hypothesis, PlanResult, RunResult

    def hyp(h, reason):
        return Hypothesis(units=np.arange(3), contacts=h.contacts, contact_normals=h.contact_normals,
                          theta=0.1, q=0.2, r=0.01, sample=0, palm2obj=h.palm2obj, joints=h.joints,
                          penetration=0.0, reason=reason, time_s=0.05)

    runs = []
    for i, h in enumerate(cases):
        rounds = (hyp(h, "no_force_closure"), hyp(h, ""))
        runs.append(RunResult(run=i, success=True, reason="", rounds=rounds,
                              trace_theta=np.zeros(2), trace_q=np.zeros(2), trace_r=np.zeros(2),
                              trace_level=np.zeros(2, np.int64), trace_round=np.array([0, 1]),
                              trace_contacts=np.zeros((2, 3, 3)), evaluations=2, time_s=0.1))
    obj = {"name": "box", "path": str(mesh_path), "sha256": file_sha256(mesh_path), "scale": 1.0}
    path = tmp_path / "plans.h5"
    from fgs.artifacts.core import InputRef

    inputs = (InputRef.of("reach", reach),) if reach is not None else ()
    plans.write(path, PlanResult("multilevel", 1, 3, tuple(runs)),
                Provenance(stage="plan", object=obj, inputs=inputs))
    return path


def test_cli_realizes_plans(tmp_path):
    from fgs.artifacts import grasps
    from fgs.cli import main
    from fgs.hand import load_hand
    from fgs.realize import synthetic

    hand = load_hand("barrett_bh8_282")
    case = synthetic.box_case(hand)
    mesh = tmp_path / "box.stl"
    trimesh.Trimesh(case.vertices, case.faces).export(mesh)
    bad = synthetic.intersecting_case(hand).hypothesis
    plans = _plans_file(tmp_path, mesh, [case.hypothesis, bad])
    out = tmp_path / "grasps.h5"
    rec = tmp_path / "realize.rrd"
    assert main(["realize", str(plans), "-o", str(out), "--record", str(rec)]) == 0
    s = grasps.summary(out)
    assert s["runs"] == 2 and s["stable_rate"] == 0.5
    assert s["rounds_mean"] == 2.0 and s["time_per_round_s"] > 0
    g, prov = grasps.read(out)
    assert g.runs[0].final.round == 1 and g.runs[0].stable
    assert g.runs[1].final is None
    assert g.runs[1].attempts[0].reason.startswith("aligned palm intersects the object")
    assert {r.role for r in prov.inputs} == {"plans", "mesh", "hand"}
    assert prov.object["sha256"] == file_sha256(mesh)
    found = rrd_entities(rec)
    assert {"/object/mesh", "/grasp/hand/palm/boxes", "/grasp/synthesized/points",
            "/grasp/realized/points", "/descent/error_mm/run_0"} <= found, found


def test_cli_refuses_a_foreign_mesh(tmp_path, capsys):
    from fgs.cli import main
    from fgs.hand import load_hand
    from fgs.realize import synthetic

    hand = load_hand("barrett_bh8_282")
    case = synthetic.box_case(hand)
    mesh = tmp_path / "box.stl"
    trimesh.Trimesh(case.vertices, case.faces).export(mesh)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis])
    other = tmp_path / "other.stl"
    trimesh.creation.icosphere(2, 0.05).export(other)
    out = tmp_path / "grasps.h5"
    assert main(["realize", str(plans), "-o", str(out), "--mesh", str(other)]) == 2
    err = capsys.readouterr().err
    assert "is not the planned object box" in err and err.count("\n") == 1
    assert not out.exists()


def _reach_file(tmp_path, hand, case, local=True):
    """A one-sample reach set (the case's posture; its pad centres as sampled points) whose
    provenance input is a stand-in hand file."""
    from fgs.artifacts import reach as reach_art
    from fgs.artifacts.core import InputRef, Provenance
    from fgs.reach.core import ReachSet
    from fgs.realize.handspec import from_hand_model

    pose = hand.fk(case.joints[None])
    spec = from_hand_model(hand)
    lp = spec.pad_centres[None] if local else None
    ln = spec.pad_normals[None] if local else None
    record = ReachSet(joints=case.joints[None], pad_centres=pose.pad_centres,
                      pad_normals=pose.pad_normals, codes=np.zeros((1, 6)), drawn=1,
                      hand=hand.name, contact_region="pad_and_tip" if local else "pad_centre",
                      local_points=lp, local_normals=ln)
    hand_file = tmp_path / "hand.yaml"
    hand_file.write_text("stand-in\n")
    path = tmp_path / "reach.h5"
    reach_art.write(path, record, Provenance(stage="reach", inputs=(InputRef.of("hand", hand_file),)))
    return path, hand_file


def _box(tmp_path):
    from fgs.hand import load_hand
    from fgs.realize import synthetic

    hand = load_hand("barrett_bh8_282")
    case = synthetic.box_case(hand)
    mesh = tmp_path / "box.stl"
    trimesh.Trimesh(case.vertices, case.faces).export(mesh)
    return hand, case, mesh


def test_cli_sampled_contact_points_from_the_plans_reach(tmp_path):
    from fgs.artifacts import grasps
    from fgs.cli import main

    hand, case, mesh = _box(tmp_path)
    reach, _ = _reach_file(tmp_path, hand, case)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis], reach=reach)
    out = tmp_path / "grasps.h5"
    assert main(["realize", str(plans), "-o", str(out), "--set",
                 "realize.contact_point=sampled"]) == 0
    g, prov = grasps.read(out)
    assert g.contact_model == "sampled" and grasps.summary(out)["contact_model"] == "sampled"
    assert g.runs[0].stable
    np.testing.assert_allclose(g.runs[0].final.local_points, _pads_local(hand))
    assert {r.role for r in prov.inputs} == {"plans", "mesh", "hand", "reach"}
    # touch does not read the reach set
    assert main(["realize", str(plans), "-o", str(out), "--set",
                 "realize.contact_point=touch"]) == 0
    g, prov = grasps.read(out)
    assert g.contact_model == "touch" and g.runs[0].final.local_points is None
    assert "reach" not in {r.role for r in prov.inputs}


def _pads_local(hand):
    from fgs.realize.handspec import from_hand_model

    return from_hand_model(hand).pad_centres


def test_cli_falls_back_when_the_reach_set_is_gone(tmp_path, caplog):
    from fgs.artifacts import grasps
    from fgs.cli import main

    hand, case, mesh = _box(tmp_path)
    reach, _ = _reach_file(tmp_path, hand, case)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis], reach=reach)
    reach.unlink()
    out = tmp_path / "grasps.h5"
    with caplog.at_level("WARNING"):
        assert main(["realize", str(plans), "-o", str(out), "--set",
                     "realize.contact_point=sampled"]) == 0
    assert "is gone" in caplog.text
    g, _ = grasps.read(out)
    assert g.contact_model == "touch (reach set missing)" and g.runs[0].stable


def test_cli_pad_centre_reach_set_realizes_by_touch(tmp_path):
    from fgs.artifacts import grasps
    from fgs.cli import main

    hand, case, mesh = _box(tmp_path)
    reach, _ = _reach_file(tmp_path, hand, case, local=False)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis], reach=reach)
    out = tmp_path / "grasps.h5"
    assert main(["realize", str(plans), "-o", str(out), "--set",
                 "realize.contact_point=sampled"]) == 0
    g, _ = grasps.read(out)
    assert g.contact_model == "touch (no sampled points)" and g.runs[0].stable


def test_cli_refuses_a_stale_reach_set(tmp_path, capsys):
    from fgs.cli import main

    hand, case, mesh = _box(tmp_path)
    reach, hand_file = _reach_file(tmp_path, hand, case)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis], reach=reach)
    hand_file.write_text("edited\n")
    out = tmp_path / "grasps.h5"
    assert main(["realize", str(plans), "-o", str(out), "--set",
                 "realize.contact_point=sampled"]) == 2
    err = capsys.readouterr().err
    assert "stale" in err and "reach" in err and err.count("\n") == 1
    assert not out.exists()
