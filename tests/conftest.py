"""Shared fixtures and helpers of the test suite.

- ``run_cli(args, capsys) -> (code, stdout, stderr)`` runs ``fgs`` in-process;
- ``assert_one_line_error(code, err, out, needle, expected_code)`` checks a refusal: the exact
  exit code, one ``fgs: error:`` line naming the problem, no output and no temporary left;
- ``box_stl`` (a box mesh), ``box_fingertips`` (its fingertips.h5), ``tiny_pipeline`` (a box's
  fingertips, hierarchy, reach and plans artifacts on a small configuration, built once),
  ``realized_box`` (a grasps.h5 of the synthetic box case realized in pybullet, built once);
- hypothesis profiles: ``quick`` (the default, inside ``make test``) and ``fuzz`` (``make fuzz``,
  ``--hypothesis-profile=fuzz``); ``fuzz_cases`` counts the generated cases, reported at the end.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import trimesh
from hypothesis import HealthCheck, settings

from fgs.cli import main

_COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.function_scoped_fixture,
                                                      HealthCheck.too_slow,
                                                      HealthCheck.data_too_large]}
# `make test` draws the same cases every run (a random byte flip once made HDF5 itself loop on a
# corrupted file, 2026-12-15); `make fuzz` keeps drawing new ones.
settings.register_profile("quick", max_examples=25, derandomize=True, **_COMMON)
settings.register_profile("fuzz", max_examples=300, **_COMMON)
settings.load_profile("quick")

#: name of a fuzz target -> generated cases run
FUZZ_CASES: dict[str, int] = {}


def count_case(target: str) -> None:
    FUZZ_CASES[target] = FUZZ_CASES.get(target, 0) + 1


def pytest_terminal_summary(terminalreporter) -> None:
    if FUZZ_CASES:
        total = sum(FUZZ_CASES.values())
        parts = ", ".join(f"{k} {v}" for k, v in sorted(FUZZ_CASES.items()))
        terminalreporter.write_line(f"fuzz: {total} generated cases ({parts})")


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_one_line_error(code: int, err: str, out: Path | None, needle: str = "",
                          expected_code: int = 2) -> None:
    """A refusal: exit ``expected_code``, one ``fgs: error:`` line with ``needle``, no output."""
    assert code == expected_code, (code, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("fgs: error: "), err
    assert needle in lines[0], lines[0]
    if out is not None:
        assert not out.exists()
        assert not list(out.parent.glob(f".{out.name}*"))  # no temporary left behind


@pytest.fixture()
def box_stl(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.08, 0.06, 0.05)).export(path)
    return path


@pytest.fixture(scope="session")
def box_fingertips(tmp_path_factory):
    """``(mesh, fingertips.h5)`` of a 12 x 8 x 10 cm box."""
    d = tmp_path_factory.mktemp("box")
    mesh = d / "box.stl"
    trimesh.creation.box((0.12, 0.08, 0.1)).export(mesh)
    out = d / "fingertips.h5"
    assert main(["extract", str(mesh), "-o", str(out)]) == 0
    return mesh, out


@pytest.fixture(scope="session")
def tiny_pipeline(tmp_path_factory, box_fingertips):
    """A directory holding box.stl, fingertips.h5, hierarchy.h5, reach.h5 and plans.h5."""
    d = tmp_path_factory.mktemp("tiny")
    mesh, ft = box_fingertips
    (d / "box.stl").write_bytes(mesh.read_bytes())
    (d / "fingertips.h5").write_bytes(ft.read_bytes())
    steps = [
        ["extract", d / "box.stl", "-o", d / "fingertips.h5"],
        ["hierarchy", d / "fingertips.h5", "-o", d / "hierarchy.h5"],
        ["reach", "-o", d / "reach.h5", "--samples", "20000", "--set", "reach.batch=20000"],
        ["plan", d / "hierarchy.h5", d / "reach.h5", "-o", d / "plans.h5", "--runs", "2",
         "--set", "plan.maxiter=15", "--set", "plan.max_rounds=3"],
    ]
    for step in steps:
        assert main([str(a) for a in step]) == 0, step
    return d


def rrd_entities(path: Path) -> set[str]:
    """Entity paths a rerun recording holds, read back with rerun's own reader."""
    from rerun.chunk import RrdReader

    summary = RrdReader(path).store().summary()
    return {line.split()[0] for line in summary.splitlines() if line.startswith("/")}


@pytest.fixture(scope="session")
def realized_box(tmp_path_factory):
    """A grasps.h5 of the synthetic box case (one stable run, one run without a hypothesis),
    the box mesh file and the hand URDF."""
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


@pytest.fixture(scope="session")
def hand():
    """The Barrett BH8-282 model (modules that need another hand define their own)."""
    from fgs.hand import load_hand

    return load_hand("barrett_bh8_282")


@pytest.fixture(scope="session")
def reach_set(hand):
    """A small reach set of ``hand`` (30 000 samples, no pinch samples, seed 0) for the
    planner's tests."""
    import numpy as np

    from fgs.reach.config import ReachConfig
    from fgs.reach.core import build_reach_set

    return build_reach_set(hand, ReachConfig(samples=30_000, batch=30_000, pinch_rounds=0),
                           np.random.default_rng(0))
