"""The dynamic hold test: a known good grasp holds, the two controls do not, the criterion and
the decomposition cache behave, and hold results round-trip through grasps.h5 and the export."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fgs.artifacts import grasps as artifact
from fgs.geometry.transforms import make_transform, rot_axis_angle
from fgs.hand import load_hand
from fgs.realize import synthetic
from fgs.realize.hold import DIRECTIONS, HoldConfig, HoldResult, control_pose, hold_rates, pose_change, within
from fgs.realize.holdsim import HoldWorld, convex_parts, hold_tests

#: a coarser decomposition than the default keeps the tests fast (boxes and spheres are convex)
RES = 100000
CFG = HoldConfig(vhacd_resolution=RES)


@pytest.fixture(scope="module")
def box_holds(realized_box, tmp_path_factory):
    """The realized box grasp tested as realized and as both controls, and the sphere grasp
    (contacts near the fingertips) with the palm backed off."""
    path, _, urdf, case = realized_box
    grasps, _ = artifact.read(path)
    rz = grasps.runs[0].final
    hand = load_hand(grasps.hand)
    cache = tmp_path_factory.mktemp("convex")
    out = {c: hold_tests(urdf, hand, case.vertices, case.faces, grasps.centroid,
                         [(0, rz.palm2obj, rz.joints)], CFG, 0.5, cache, c)[0]
           for c in ("grasp", "backoff", "open")}
    sphere = synthetic.sphere_case(hand, subdivisions=3)
    out["sphere backoff"] = hold_tests(urdf, hand, sphere.vertices, sphere.faces, np.zeros(3),
                                       [(0, sphere.palm2obj, sphere.joints)], CFG, 0.5,
                                       cache, "backoff")[0]
    return out, cache, case


def test_a_stable_box_grasp_holds_in_every_direction(box_holds):
    res, *_ = box_holds
    assert res["grasp"].holds, (res["grasp"].shift, res["grasp"].turn)
    assert res["grasp"].fingers == 3


def test_the_controls_drop_the_object(box_holds):
    res, *_ = box_holds
    for control in ("open", "sphere backoff"):
        r = res[control]
        assert not r.holds
        assert (~r.held).sum() >= 4, (control, r.held)  # dropped in most directions, not a fluke
        assert r.shift.max() > 0.5  # it fell, it did not just tilt past the tolerance
        assert r.fingers < 3  # released: the control proper (docs/hold.md)


def test_backoff_keeps_long_pads_on_a_box(box_holds):
    """Known answer for the backed-off control on the box: the 48 mm pads lie along the box's
    faces, so 3 cm back they still touch them and the grasp still holds (docs/hold.md)."""
    res, *_ = box_holds
    assert res["backoff"].holds and res["backoff"].fingers == 3  # still gripping the faces


def test_worm_fingers_are_not_pushed_open(realized_box, box_holds):
    """After the squeeze a motor driving a proximal joint open with 5 N m: the worm-gear finger
    does not move, the backdrivable one opens."""
    path, _, urdf, case = realized_box
    _, cache, _ = box_holds
    grasps, _ = artifact.read(path)
    rz, hand = grasps.runs[0].final, load_hand(grasps.hand)
    flexion = [j for f in hand.fingers for j in (f.proximal, f.distal)]
    parts = convex_parts(case.vertices, case.faces, cache, RES)
    opened = {}
    for worm in (True, False):
        cfg = HoldConfig(vhacd_resolution=RES, worm=worm)
        with HoldWorld(urdf, hand.joint_names, parts, grasps.centroid, flexion, cfg, 0.5) as w:
            w.test(rz.palm2obj, rz.joints)
            pb, jid = w._pb, w.joint_ids[hand.fingers[0].proximal]
            before = pb.getJointState(w.hand, jid, physicsClientId=w.c)[0]
            pb.setJointMotorControl2(w.hand, jid, pb.POSITION_CONTROL, targetPosition=0.0,
                                     force=5.0, physicsClientId=w.c)
            w._steps(0.5)
            opened[worm] = before - pb.getJointState(w.hand, jid, physicsClientId=w.c)[0]
    assert abs(opened[True]) < 1e-3 and opened[False] > 0.1, opened


@pytest.mark.parametrize("spinning", [0.0, 0.002])
def test_torsional_friction_is_the_objects_and_switched_on(realized_box, box_holds, spinning):
    """The set-up, not the physics: Bullet combines spinning friction as s_a f_b + s_b f_a, so
    with the object carrying s (and a negligible rolling friction) and the hand s = 0, f = 1,
    the pad contact's torsional coefficient is s."""
    path, _, urdf, case = realized_box
    _, cache, _ = box_holds
    grasps, _ = artifact.read(path)
    hand = load_hand(grasps.hand)
    parts = convex_parts(case.vertices, case.faces, cache, RES)
    cfg = HoldConfig(vhacd_resolution=RES, spinning=spinning)
    with HoldWorld(urdf, hand.joint_names, parts, grasps.centroid, [], cfg, 0.5) as w:
        pb = w._pb
        obj = pb.getDynamicsInfo(w.obj, -1, physicsClientId=w.c)
        pad = pb.getDynamicsInfo(w.hand, w.joint_ids[hand.fingers[0].distal],
                                 physicsClientId=w.c)
    lateral, rolling, spin = obj[1], obj[6], obj[7]
    assert lateral == pytest.approx(0.5) and spin == pytest.approx(spinning)
    assert (rolling > 0) == (spinning > 0) and rolling <= 1e-6
    assert pad[1] == pytest.approx(1.0) and pad[7] == 0.0
    combined = spin * pad[1] + pad[7] * lateral
    assert combined == pytest.approx(spinning)


@pytest.mark.parametrize("iterations", [50, 500])
def test_the_world_solves_contacts_with_the_configured_iterations(realized_box, box_holds,
                                                                 iterations):
    """The set-up: pybullet's default of 50 solver iterations did not converge on the
    catalogue's grasps (docs/hold.md), so the world takes the configured count and step."""
    path, _, urdf, case = realized_box
    _, cache, _ = box_holds
    grasps, _ = artifact.read(path)
    hand = load_hand(grasps.hand)
    parts = convex_parts(case.vertices, case.faces, cache, RES)
    cfg = HoldConfig(vhacd_resolution=RES, solver_iterations=iterations, time_step=1 / 480)
    with HoldWorld(urdf, hand.joint_names, parts, grasps.centroid, [], cfg, 0.5) as w:
        got = w._pb.getPhysicsEngineParameters(physicsClientId=w.c)
    assert got["numSolverIterations"] == iterations
    assert got["fixedTimeStep"] == pytest.approx(1 / 480)
    assert HoldConfig().solver_iterations == 500


def test_decomposition_is_cached_per_mesh(box_holds):
    _, cache, case = box_holds
    files = sorted(cache.glob("*.obj"))
    assert len(files) == 2  # the box and the sphere
    first = convex_parts(case.vertices, case.faces, cache, RES)
    assert first in files and len(first.stem) == 64 + 1 + len(str(RES))
    before = first.stat().st_mtime_ns
    assert convex_parts(case.vertices, case.faces, cache, RES) == first
    assert first.stat().st_mtime_ns == before


def test_criterion_and_rates():
    cfg = HoldConfig()
    a = np.eye(4)
    b = make_transform(rot_axis_angle(np.array([0.0, 0, 1]), np.asarray(np.deg2rad(10.0))),
                       np.array([0.01, 0.0, 0.0]))
    shift, turn = pose_change(a, b)
    assert shift == pytest.approx(0.01) and turn == pytest.approx(np.deg2rad(10.0))
    assert within(cfg, shift, turn)
    assert not within(cfg, 0.021, 0.0) and not within(cfg, 0.0, np.deg2rad(16.0))
    held = [HoldResult(0, np.ones(6, bool), np.zeros(6), np.zeros(6)),
            HoldResult(1, np.array([1, 0, 1, 1, 1, 1], bool), np.zeros(6), np.zeros(6))]
    rates = hold_rates(held)
    assert rates["hold"] == 0.5 and rates["-x"] == 0.5 and rates["+x"] == 1.0
    assert np.isnan(hold_rates([])["hold"])


def test_controls_move_the_palm_back_or_open_the_fingers():
    palm = make_transform(np.eye(3), np.array([0.0, 0.0, 0.1]))
    q = np.full(8, 0.5)
    p, j = control_pose("backoff", palm, q, [1, 2], 0.03)
    np.testing.assert_allclose(p[:3, 3], [0, 0, 0.07])
    np.testing.assert_array_equal(j, q)
    p, j = control_pose("open", palm, q, [1, 2], 0.03)
    np.testing.assert_array_equal(j[[1, 2]], 0.0)
    assert j[0] == 0.5
    with pytest.raises(ValueError, match="unknown hold control"):
        control_pose("shake", palm, q, [1], 0.03)


def test_holds_round_trip_and_reach_the_export(realized_box, box_holds, tmp_path):
    import dataclasses

    jsonschema = pytest.importorskip("jsonschema")
    from fgs.export.io import load_schema
    from fgs.export.pipeline import export_file

    path, *_ = realized_box
    res, *_ = box_holds
    grasps, prov = artifact.read(path)
    with_holds = dataclasses.replace(grasps, holds=(res["grasp"],), hold_config=CFG.to_dict())
    out = artifact.write(tmp_path / "held.h5", with_holds, prov)
    back, _ = artifact.read(out)
    np.testing.assert_array_equal(back.holds[0].held, res["grasp"].held)
    assert back.holds[0].fingers == res["grasp"].fingers == 3
    assert back.hold_config["mass"] == 0.2
    s = artifact.summary(out)
    assert s["hold_tested"] == 1 and set(s["hold_directions"]) == set(DIRECTIONS)
    export_file(out, tmp_path / "g.json")
    doc = json.loads((tmp_path / "g.json").read_text())
    jsonschema.Draft202012Validator(load_schema()).validate(doc)
    assert doc["grasps"][0]["hold"]["held"] == res["grasp"].holds
    assert artifact.summary(path).get("hold_tested") is None  # no test, no hold figures


@pytest.mark.parametrize("damage, needle", [
    ("run", "/hold/run holds indices"), ("held", "/hold/held has shape"),
    ("shift", "/hold/shift has shape")])
def test_a_damaged_hold_group_is_refused(realized_box, tmp_path, damage, needle):
    import dataclasses

    import h5py

    from fgs.errors import ArtifactError

    path, *_ = realized_box
    grasps, prov = artifact.read(path)
    res = HoldResult(0, np.ones(6, bool), np.zeros(6), np.zeros(6))
    out = artifact.write(tmp_path / "held.h5", dataclasses.replace(
        grasps, holds=(res,), hold_config=CFG.to_dict()), prov)
    with h5py.File(out, "a") as f:
        del f["hold"][damage]
        f["hold"][damage] = {"run": np.array([len(grasps.runs)]), "held": np.ones((1, 5), bool),
                             "shift": np.zeros((2, 6))}[damage]
    with pytest.raises(ArtifactError, match=needle):
        artifact.read(out)


def test_eval_hold_cli(realized_box, tmp_path):
    import csv

    from fgs.cli import main

    path, *_ = realized_box
    # a config of its own, so the decomposition cache lands in tmp_path/artifacts
    (tmp_path / "pipeline.yaml").write_text("seed: 7\n")
    assert main(["eval", "hold", str(path), "-o", str(tmp_path / "out"), "--workers", "1",
                 "--config", str(tmp_path / "pipeline.yaml"),
                 "--set", f"hold.vhacd_resolution={RES}", "--set", "hold.duration_s=0.5"]) == 0
    with (tmp_path / "out" / "hold.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["stable_pct"]) == 50.0 and float(row["tested"]) == 1
    assert float(row["hold_pct"]) == 100.0 and float(row["open_hold_pct"]) == 0.0
    assert float(row["gripping_pct"]) == 100.0 and float(row["backoff_gripping_pct"]) == 100.0
    assert len(list((tmp_path / "artifacts" / "cache" / "convex").glob("*.obj"))) == 1
    # the report picks hold.h5 up: the box grasp and its backed-off hand both grip and hold
    assert main(["eval", "report", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "REPORT.md").read_text()
    assert "## Beyond the paper — do the stable grasps hold?" in text
    assert "100–100 % of the stable grasps hold in all six directions; every object meets" in text
    assert "100–100 % of the backed-off hands still touch the object with all three" in text
    assert "released ones" not in text  # none was released


def test_eval_hold_on_dask_gives_what_one_process_gives(realized_box, tmp_path):
    """Each pass as a task on a 2-worker LocalCluster (the judge pass too): the same table,
    every mesh decomposed once (its own task) although both workers need it."""
    from fgs.batch.runner import open_client
    from fgs.config import load_config
    from fgs.eval.hold import hold

    path, *_ = realized_box
    (tmp_path / "pipeline.yaml").write_text("seed: 7\n")
    cfg = load_config(tmp_path / "pipeline.yaml", [f"hold.vhacd_resolution={RES}",
                                                   "hold.duration_s=0.5"])
    local = hold(cfg, [path], judge=True)
    seen = []
    with open_client(cfg, workers=2) as client:
        spread = hold(cfg, [path], client=client, tick=seen.append, judge=True)
    assert local.meta["workers"] == 1 and spread.meta["workers"] == 2
    assert len(seen) == 4  # the grasps, the two controls and the judge pass, one task each
    from fgs.eval.results import table_rows

    np.testing.assert_equal(local.tables["hold"], spread.tables["hold"])  # NaN == NaN here
    assert table_rows(local.tables["hold"])[0]["tested"] == 1
    assert len(list((tmp_path / "artifacts" / "cache" / "convex").glob("*.obj"))) == 1
    assert not list((tmp_path / "artifacts" / "cache" / "convex").glob(".*.tmp"))


def test_eval_hold_refuses_workers_with_scheduler(tmp_path):
    from fgs.cli import main

    assert main(["eval", "hold", str(tmp_path / "g.h5"), "-o", str(tmp_path), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2


def test_hold_report_names_the_objects_below_target():
    from fgs.eval.holdreport import hold_section
    from fgs.eval.results import EvalResult, make_table

    row = {"object": "o", "size": "r1", "runs": 4, "stable_pct": 100.0, "distinct_stable": 4,
           "tested": 4, "hold_pct": 75.0, "gripping_pct": 100.0, "backoff_hold_pct": 25.0,
           "backoff_gripping_pct": 25.0, "backoff_released_hold_pct": 0.0, "open_hold_pct": 0.0,
           **{f"hold_{d}_pct": 100.0 for d in DIRECTIONS}}
    res = EvalResult("hold", {"hold": make_table([row, {**row, "object": "p", "tested": 0}])},
                     {}, {"hold": HoldConfig(worm=True).to_dict(), "friction": 0.5}, 1.0)
    body, notes = hold_section(res)
    assert "| o | r1 | 4 | 100 | 4 | 4 | 75 |" in body
    assert any("75–75 %" in n and "below the 90 % target: o." in n for n in notes)
    assert any("released ones (fewer than three fingers on) at most 0 %" in n for n in notes)
    assert "No stable grasp to test: p." in notes and "non-backdrivable" in notes[0]


def test_realize_hold_cli_stores_the_test(tmp_path, capsys):
    from test_realize_cli import _box, _plans_file

    from fgs.cli import main

    _, case, mesh = _box(tmp_path)
    plans = _plans_file(tmp_path, mesh, [case.hypothesis])
    (tmp_path / "pipeline.yaml").write_text("seed: 7\n")
    out = tmp_path / "grasps.h5"
    assert main(["realize", str(plans), "-o", str(out), "--hold", "--config",
                 str(tmp_path / "pipeline.yaml"), "--set", f"hold.vhacd_resolution={RES}"]) == 0
    assert "hold             100 % of 1 stable" in capsys.readouterr().out
    g, prov = artifact.read(out)
    assert len(g.holds) == 1 and g.holds[0].run == 0 and g.holds[0].holds
    assert g.hold_config["friction"] == 0.5 and prov.config["hold"]["vhacd_resolution"] == RES
    # the registry's skip rule knows the hold section: a rerun with --hold skips this file, a
    # rerun without it (or with another hold setting) does not
    from fgs.config import load_config
    from fgs.registry import is_fresh

    cfg = load_config(tmp_path / "pipeline.yaml", [f"hold.vhacd_resolution={RES}"])
    assert is_fresh("realize", cfg, out, {"plans": plans}, hold=True)
    assert not is_fresh("realize", cfg, out, {"plans": plans})
    other = load_config(tmp_path / "pipeline.yaml", ["hold.mass=0.3",
                                                     f"hold.vhacd_resolution={RES}"])
    assert not is_fresh("realize", other, out, {"plans": plans}, hold=True)


def test_results_do_not_depend_on_the_other_grasps(realized_box, tmp_path):
    """Each grasp gets a fresh world: a grasp tested after another gives the same numbers."""
    path, _, urdf, case = realized_box
    grasps, _ = artifact.read(path)
    rz = grasps.runs[0].final
    hand = load_hand(grasps.hand)
    cfg = HoldConfig(vhacd_resolution=RES, duration_s=0.3)
    # first a grasp that drops the object (fingers open): in a reused world its contact
    # caches changed the next grasp's numbers
    opened = rz.joints.copy()
    opened[[j for f in hand.fingers for j in (f.proximal, f.distal)]] = 0.0
    both = hold_tests(urdf, hand, case.vertices, case.faces, grasps.centroid,
                      [(0, rz.palm2obj, opened), (1, rz.palm2obj, rz.joints)], cfg, 0.5, tmp_path)
    alone = hold_tests(urdf, hand, case.vertices, case.faces, grasps.centroid,
                       [(1, rz.palm2obj, rz.joints)], cfg, 0.5, tmp_path)
    np.testing.assert_array_equal(both[1].shift, alone[0].shift)
    np.testing.assert_array_equal(both[1].turn, alone[0].turn)


def test_judge_row_counts_each_models_agreement_with_the_hold_test():
    """judge_row on stand-ins: four judged grasps, three held; the point model calls one stable
    (a held one: agrees on 2 of 4), the line model three (all held: agrees on 4 of 4); without
    the line model's Q its verdict is the point model's where that one is stable, and NaN
    (not recorded) where it is not."""
    from functools import partial
    from types import SimpleNamespace as NS

    from fgs.eval.hold import JUDGE_COLUMNS, judge_row
    from fgs.realize.core import Realization

    def final(q_point, q_line):  # a realized grasp with only the pads touching, both Qs
        f = NS(q_point=q_point, q_line=q_line, ok=True)
        f.stable_with = partial(Realization.stable_with, f)
        return f

    finals = [final(0.01, 0.02), final(0.0, 0.01), final(0.0, 0.03), final(0.0, 0.0)]
    grasps = NS(runs=[NS(final=f) for f in finals])
    results = [NS(run=i, holds=h) for i, h in enumerate([True, True, True, False])]
    row = judge_row(grasps, results)
    assert set(row) == set(JUDGE_COLUMNS)
    assert row["judged"] == 4 and row["judged_hold_pct"] == 75.0
    assert (row["point_stable_pct"], row["point_agree_pct"]) == (25.0, 50.0)
    assert (row["line_stable_pct"], row["line_agree_pct"]) == (75.0, 100.0)
    implied = NS(runs=[NS(final=final(0.01, float("nan")))])
    row = judge_row(implied, [NS(run=0, holds=True)])
    assert row["point_agree_pct"] == 100.0 and row["line_agree_pct"] == 100.0
    old = NS(runs=[NS(final=final(0.0, float("nan")))])
    row = judge_row(old, [NS(run=0, holds=True)])
    assert row["point_agree_pct"] == 0.0 and np.isnan(row["line_agree_pct"])


def test_eval_hold_judges_every_realized_grasp(realized_box, tmp_path):
    """--judge: one more pass per file, over the runs realized with only the pads touching
    (the box's stable run; the run without a hypothesis is not realized), both models' verdict
    set against the hold test's."""
    from fgs.cli import main

    path, *_ = realized_box
    (tmp_path / "pipeline.yaml").write_text("seed: 7\n")
    assert main(["eval", "hold", str(path), "--judge", "-o", str(tmp_path / "out"),
                 "--workers", "1", "--config", str(tmp_path / "pipeline.yaml"),
                 "--set", f"hold.vhacd_resolution={RES}", "--set", "hold.duration_s=0.5"]) == 0
    import csv

    with (tmp_path / "out" / "hold.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["judged"]) == 1 and float(row["judged_hold_pct"]) == 100.0
    for model in ("point", "line"):
        assert float(row[f"{model}_stable_pct"]) == 100.0
        assert float(row[f"{model}_agree_pct"]) == 100.0
