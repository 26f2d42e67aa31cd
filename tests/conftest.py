"""Shared fixtures: a realized synthetic grasp (the box case) as a grasps.h5 on disk."""

from __future__ import annotations

import pytest
import trimesh

from fgs.artifacts import grasps as artifact
from fgs.artifacts.core import Provenance, file_sha256
from fgs.hand import JOINT_NAMES, load_hand
from fgs.hand.urdf import write_urdf
from fgs.realize import synthetic
from fgs.realize.config import RealizeConfig
from fgs.realize.core import realize_run
from fgs.realize.handspec import from_hand_model
from fgs.realize.sim import Simulator
from fgs.realize.surface import SurfaceNormals, mass_properties, quality_function


@pytest.fixture(scope="session")
def realized_box(tmp_path_factory):
    """A grasps.h5 of the synthetic box case (one stable run, one run without a hypothesis),
    the box mesh file and the hand URDF."""
    d = tmp_path_factory.mktemp("export")
    hand = load_hand("barrett_bh8_282")
    urdf = write_urdf(hand, d / "hand.urdf")
    case = synthetic.box_case(hand)
    mesh = d / "box.stl"
    trimesh.Trimesh(case.vertices, case.faces).export(mesh)
    c, lam = mass_properties(case.vertices, case.faces)
    q = quality_function(c, lam, 0.5, 8)
    spec = from_hand_model(hand)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        normals = SurfaceNormals(case.vertices, case.faces)
        runs = (realize_run(sim, spec, [case.hypothesis], RealizeConfig(), q, normals),
                realize_run(sim, spec, [], RealizeConfig(), q, normals, rounds_total=2))
    gs = artifact.GraspSet(runs, hand.name, tuple(hand.link_names), c, lam)
    path = artifact.write(d / "grasps.h5", gs, Provenance(
        stage="realize", object={"name": "box", "path": str(mesh), "sha256": file_sha256(mesh),
                "scale": 1.0}))
    assert gs.runs[0].stable  # the known answer the export tests build on
    return path, mesh, urdf, case
