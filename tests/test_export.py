"""``fgs export``: the JSON validates against its schema, joint names are the URDF's, and the
exported pose + joints reproduce the realized contacts in a fresh pybullet with the URDF."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from fgs.artifacts import grasps as artifact
from fgs.artifacts.core import file_sha256
from fgs.cli import main
from fgs.export.core import export_grasps, pregrasp
from fgs.export.io import load_schema
from fgs.export.pipeline import export_file
from fgs.geometry.transforms import quat_to_matrix, quat_xyzw_to_wxyz
from fgs.hand import JOINT_NAMES
from fgs.realize.config import RealizeConfig

jsonschema = pytest.importorskip("jsonschema")


def _validator():
    schema = load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_json_export_validates_and_names_the_urdf_joints(realized_box, tmp_path):
    path, mesh, urdf, _ = realized_box
    out = tmp_path / "g.json"
    assert main([ "export", str(path), "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    _validator().validate(doc)
    assert len(doc["grasps"]) == 1 and doc["grasps"][0]["run"] == 0
    urdf_joints = [j.get("name") for j in ET.parse(urdf).getroot().iter("joint")]
    assert doc["joint_names"] == urdf_joints
    assert list(doc["grasps"][0]["joints"]) == urdf_joints
    assert doc["provenance"]["object"]["sha256"] == file_sha256(mesh)
    assert doc["provenance"]["hand"]["name"] == "barrett_bh8_282"


def test_schema_rejects_a_broken_export(realized_box, tmp_path):
    path, *_ = realized_box
    out = export_file(path, tmp_path / "g.json")
    doc = json.loads((tmp_path / "g.json").read_text())
    assert out.grasps
    v = _validator()
    bad = json.loads(json.dumps(doc))
    bad["grasps"][0]["palm"]["quaternion_xyzw"] = [0.0, 0.0, 1.0]
    assert not v.is_valid(bad)
    bad = json.loads(json.dumps(doc))
    del bad["provenance"]["object"]["sha256"]
    assert not v.is_valid(bad)


def test_pose_encodings_agree(realized_box, tmp_path):
    path, *_ = realized_box
    export_file(path, tmp_path / "g.json", backoff=0.04)
    g = json.loads((tmp_path / "g.json").read_text())["grasps"][0]
    m = np.array(g["palm"]["matrix"])
    q = np.array(g["palm"]["quaternion_xyzw"])
    np.testing.assert_allclose(quat_to_matrix(quat_xyzw_to_wxyz(q)), m[:3, :3], atol=1e-12)
    np.testing.assert_allclose(g["palm"]["position"], m[:3, 3])
    pre = np.array(g["pregrasp"]["matrix"])
    # Backed off 4 cm along -z of the palm (away from the object), same orientation.
    np.testing.assert_allclose(pre[:3, 3], m[:3, 3] - 0.04 * m[:3, 2], atol=1e-12)
    np.testing.assert_allclose(pre[:3, :3], m[:3, :3])
    np.testing.assert_allclose(pregrasp(m, 0.0), m)


def test_npz_matches_json(realized_box, tmp_path):
    path, *_ = realized_box
    export_file(path, tmp_path / "g.json")
    export_file(path, tmp_path / "g.npz")
    doc = json.loads((tmp_path / "g.json").read_text())
    with np.load(tmp_path / "g.npz") as z:
        assert list(z["joint_names"]) == doc["joint_names"]
        np.testing.assert_allclose(z["palm2obj"][0], doc["grasps"][0]["palm"]["matrix"])
        np.testing.assert_allclose(z["joints"][0], list(doc["grasps"][0]["joints"].values()))
        assert json.loads(str(z["provenance"]))["object"]["name"] == "box"


def test_exported_pose_reproduces_the_contacts_in_pybullet(realized_box, tmp_path):
    """What a robot user does: load the URDF, set base pose + named joints, query contacts."""
    import pybullet as pb

    path, _, urdf, case = realized_box
    export_file(path, tmp_path / "g.json")
    g = json.loads((tmp_path / "g.json").read_text())["grasps"][0]
    cid = pb.connect(pb.DIRECT)
    try:
        hand = pb.loadURDF(str(urdf), useFixedBase=True, flags=pb.URDF_USE_IMPLICIT_CYLINDER,
                           physicsClientId=cid)
        col = pb.createCollisionShape(pb.GEOM_MESH, vertices=case.vertices.tolist(),
                                      indices=case.faces.ravel().tolist(),
                                      flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=cid)
        obj = pb.createMultiBody(0, col, physicsClientId=cid)
        pb.changeDynamics(obj, -1, collisionMargin=0.0, physicsClientId=cid)
        # pybullet's base pose is the root link's inertial frame: compose the palm pose with it.
        inertial_pos, inertial_orn = pb.getDynamicsInfo(hand, -1, physicsClientId=cid)[3:5]
        pos, orn = pb.multiplyTransforms(g["palm"]["position"], g["palm"]["quaternion_xyzw"],
                                         inertial_pos, inertial_orn)
        pb.resetBasePositionAndOrientation(hand, pos, orn, physicsClientId=cid)
        link_of, joint_of = {}, {}
        for j in range(pb.getNumJoints(hand, physicsClientId=cid)):
            info = pb.getJointInfo(hand, j, physicsClientId=cid)
            joint_of[info[1].decode()] = j
            link_of[info[12].decode()] = j
        for name, value in g["joints"].items():
            pb.resetJointState(hand, joint_of[name], value, physicsClientId=cid)
        probe = pb.createCollisionShape(pb.GEOM_SPHERE, radius=1e-4, physicsClientId=cid)
        for k, link in enumerate(("f1_distal", "f2_distal", "f3_distal")):
            near = pb.getClosestPoints(hand, obj, 0.01, linkIndexA=link_of[link], physicsClientId=cid)
            assert min(r[8] for r in near) <= RealizeConfig().contact_distance
            # The exported contact lies on this pad link's surface (within 1.5 mm).
            on_link = pb.getClosestPoints(hand, -1, 0.01, linkIndexA=link_of[link],
                                          collisionShapeB=probe,
                                          collisionShapePositionB=g["contacts"][k],
                                          physicsClientId=cid)
            assert on_link and min(r[8] for r in on_link) <= 1.5e-3
        others = [n for n in link_of if not n.endswith("distal")]
        for link in others:
            near = pb.getClosestPoints(hand, obj, RealizeConfig().contact_distance,
                                       linkIndexA=link_of[link], physicsClientId=cid)
            assert not near, f"{link} touches the object"
    finally:
        pb.disconnect(cid)


def test_export_refuses_bad_suffix_and_negative_backoff(realized_box, tmp_path):
    path, *_ = realized_box
    assert main(["export", str(path), "-o", str(tmp_path / "g.txt")]) == 2
    assert not (tmp_path / "g.txt").exists()
    grasps, _ = artifact.read(path)
    with pytest.raises(ValueError, match="backoff"):
        export_grasps(grasps, JOINT_NAMES, backoff=-0.01)
