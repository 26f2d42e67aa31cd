"""The grasps artifact: round trip, summary, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.artifacts import grasps as artifact
from fgs.artifacts.core import Provenance, open_artifact
from fgs.errors import ArtifactError
from fgs.hand import JOINT_NAMES, load_hand
from fgs.hand.urdf import write_urdf
from fgs.realize import synthetic
from fgs.realize.config import RealizeConfig
from fgs.realize.core import Hypothesis, realize_run
from fgs.realize.handspec import from_hand_model
from fgs.realize.sim import Simulator
from fgs.realize.surface import SurfaceNormals, mass_properties, quality_function


@pytest.fixture(scope="module")
def grasp_set(tmp_path_factory):
    hand = load_hand("barrett_bh8_282")
    spec = from_hand_model(hand)
    urdf = write_urdf(hand, tmp_path_factory.mktemp("hand") / "hand.urdf")
    case = synthetic.box_case(hand)
    bad = synthetic.intersecting_case(hand).hypothesis
    c, lam = mass_properties(case.vertices, case.faces)
    q = quality_function(c, lam, 0.5, 8)
    runs = []
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        normals = SurfaceNormals(case.vertices, case.faces)
        runs.append(realize_run(sim, spec, [case.hypothesis], RealizeConfig(), q, normals))
        hb = Hypothesis(bad.contacts, bad.contact_normals, bad.palm2obj, bad.joints, round=0,
                        plan_time_s=0.2)
        runs.append(realize_run(sim, spec, [hb], RealizeConfig(), q, normals,
                                rounds_total=3, plan_time_total=0.6))
        runs.append(realize_run(sim, spec, [], RealizeConfig(), q, normals, rounds_total=2,
                                plan_time_total=0.1))
    return artifact.GraspSet(tuple(runs), hand.name, tuple(hand.link_names), c, lam)


def test_round_trip(grasp_set, tmp_path):
    path = artifact.write(tmp_path / "grasps.h5", grasp_set, Provenance(stage="realize"))
    back, prov = artifact.read(path)
    assert prov.stage == "realize"
    assert len(back.runs) == 3
    for a, b in zip(grasp_set.runs, back.runs, strict=True):
        assert (a.chosen, a.rounds, a.attempted_rounds) == (b.chosen, b.rounds, b.attempted_rounds)
        assert a.time_s == pytest.approx(b.time_s)
        for x, y in zip(a.attempts, b.attempts, strict=True):
            assert (x.ok, x.stable, x.reason, x.touching) == (y.ok, y.stable, y.reason, y.touching)
            for name in ("palm2obj", "joints", "contacts", "normals", "targets", "opened",
                         "locked", "error_trace", "stage_joints", "stage_palm", "q_point",
                         "q_line", "contact_ends"):
                np.testing.assert_array_equal(getattr(x, name), getattr(y, name))
    box = grasp_set.runs[0].final  # the realized box grasp: the point model's Q, the segments
    assert box.q_point == box.q > 0 and np.isfinite(box.contact_ends).all()
    back_box = back.runs[0].final  # the line model's Q not computed (NaN), its verdict kept
    assert np.isnan(back_box.q_line) and back_box.stable_with("line")
    np.testing.assert_array_equal(back.stable, [True, False, False])
    np.testing.assert_array_equal(back.rounds, [1, 3, 2])


def test_summary(grasp_set, tmp_path):
    path = artifact.write(tmp_path / "grasps.h5", grasp_set, Provenance(stage="realize"))
    s = artifact.summary(path)
    assert s["runs"] == 3
    assert s["stable_rate"] == pytest.approx(1 / 3)
    assert s["rounds_mean"] == pytest.approx(2.0)
    assert 0 <= s["contact_error_m_median"] < 5e-3
    total_time = sum(r.time_s for r in grasp_set.runs)
    assert s["time_per_round_s"] == pytest.approx(total_time / 6)
    assert s["failure_reasons"] == {"aligned palm intersects the object": 1,
                                    "no hypothesis passed the plan": 1}


def test_wrong_kind_is_refused(grasp_set, tmp_path):
    path = artifact.write(tmp_path / "grasps.h5", grasp_set, Provenance(stage="realize"))
    with pytest.raises(ArtifactError, match="expected a 'plans' artifact"):
        with open_artifact(path, "plans", (1,)):
            pass
