"""End-to-end smoke test: every stage through the CLI on the generated milk box.

extract -> hierarchy -> reach -> plan -> realize -> inspect, on a small configuration, checking
that each artifact is written, names its inputs, and that the pipeline produces grasps.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import rrd_entities

from fgs.artifacts.command import inspect_artifact
from fgs.cli import main
from fgs.objects.milkbox import milk_box_mesh

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("e2e")
    v, f = milk_box_mesh()
    trimesh.Trimesh(v, f, process=False).export(d / "milk_box.stl")
    (d / "pipeline.yaml").write_text(
        "seed: 3\n"
        "objects:\n  milk_box:\n    path: milk_box.stl\n"
        "reach:\n  samples: 20000\n  batch: 20000\n"
        "plan:\n  runs: 4\n  maxiter: 40\n  max_rounds: 10\n"
    )
    cfg = ["--config", str(d / "pipeline.yaml")]
    steps = [
        ["extract", "milk_box", "--fingertip", "r1", "-o", str(d / "fingertips.h5"),
         "--record", str(d / "fingertips.rrd")],
        ["hierarchy", str(d / "fingertips.h5"), "-o", str(d / "hierarchy.h5")],
        ["reach", "-o", str(d / "reach.h5")],
        ["plan", str(d / "hierarchy.h5"), str(d / "reach.h5"), "-o", str(d / "plans.h5"),
         "--record", str(d / "plans.rrd")],
        ["realize", str(d / "plans.h5"), "-o", str(d / "grasps.h5"),
         "--record", str(d / "grasps.rrd")],
    ]
    for step in steps:
        assert main(step + cfg) == 0, step
    return d


def test_every_stage_writes_its_artifact(run_dir):
    kinds = {"fingertips": "extract", "hierarchy": "hierarchy", "reach": "reach",
             "plans": "plan", "grasps": "realize"}
    for kind, stage in kinds.items():
        info = inspect_artifact(run_dir / f"{kind}.h5")
        assert info["kind"] == kind and info["provenance"]["stage"] == stage
    expected = {"fingertips.rrd": {"/object/units/points", "/object/cloud"},
                "plans.rrd": {"/plan/cloud", "/plan/run_0/contacts", "/curves/run_0/theta"},
                "grasps.rrd": {"/object/mesh", "/grasp/synthesized/points", "/grasp/hand/palm/boxes"}}
    for rec, entities in expected.items():
        found = rrd_entities(run_dir / rec)
        assert entities <= found, (rec, entities - found)


def test_provenance_chains_back_to_the_object(run_dir):
    grasps = inspect_artifact(run_dir / "grasps.h5")
    assert grasps["provenance"]["object"]["name"] == "milk_box"
    roles = {ref["role"] for ref in grasps["provenance"]["inputs"]}
    assert "plans" in roles
    plans = inspect_artifact(run_dir / "plans.h5")
    assert {ref["role"] for ref in plans["provenance"]["inputs"]} >= {"hierarchy", "reach"}


def test_the_pipeline_finds_stable_grasps(run_dir):
    plans = inspect_artifact(run_dir / "plans.h5")
    grasps = inspect_artifact(run_dir / "grasps.h5")
    assert plans["runs"] == 4 and plans["success_rate"] > 0
    assert grasps["runs"] == 4 and grasps["stable_rate"] > 0
    assert np.isfinite(grasps["time_per_round_s"])


def test_inspect_json_is_one_object(run_dir, capsys):
    assert main(["inspect", str(run_dir / "grasps.h5"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {"kind", "schema_version", "provenance", "stable_rate"} <= set(info)
