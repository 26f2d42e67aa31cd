"""Realization in pybullet (CONVENTIONS.md §7): posing, the four steps, acceptance of synthetic grasps."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.geometry.transforms import make_transform, rot_axis_angle
from fgs.hand import JOINT_NAMES, load_hand
from fgs.hand.urdf import write_urdf
from fgs.realize import synthetic
from fgs.realize.config import RealizeConfig
from fgs.realize.contacts import pad_centres
from fgs.realize.core import Hypothesis, realize_hypothesis, realize_run
from fgs.realize.handspec import from_hand_model
from fgs.realize.sim import Simulator
from fgs.realize.surface import SurfaceNormals, mass_properties, quality_function


@pytest.fixture(scope="module")
def hand():
    return load_hand("barrett_bh8_282")


@pytest.fixture(scope="module")
def urdf(hand, tmp_path_factory):
    return write_urdf(hand, tmp_path_factory.mktemp("hand") / "hand.urdf")


@pytest.fixture(scope="module")
def spec(hand):
    return from_hand_model(hand)


def _run(case, urdf, spec, cfg=None):
    cfg = cfg or RealizeConfig()
    c, lam = mass_properties(case.vertices, case.faces)
    quality = quality_function(c, lam, 0.5, 8)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        return realize_hypothesis(sim, spec, case.hypothesis, cfg, quality,
                                  SurfaceNormals(case.vertices, case.faces))


def test_posing_reproduces_fk_pads(hand, urdf, spec):
    """pybullet posed with palm2obj and joints puts the pads where FK + palm2obj predicts."""
    case = synthetic.box_case(hand)
    rng = np.random.default_rng(3)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        rows = [sim.link_index(n) for n in spec.pad_links]
        for _ in range(5):
            q = rng.uniform(hand.lower, hand.upper)
            palm2obj = case.palm2obj.copy()
            palm2obj[:3, 3] += rng.normal(scale=0.05, size=3)
            sim.set_state(palm2obj, q)
            got = pad_centres(sim, spec, rows)
            pose = hand.fk(q[None])
            want = pose.pad_centres[0] @ palm2obj[:3, :3].T + palm2obj[:3, 3]
            np.testing.assert_allclose(got, want, atol=1e-6)
            frames = sim.link_frames()
            np.testing.assert_allclose(frames, palm2obj @ pose.link_frames[0], atol=1e-6)


def test_distances_are_exact_on_a_mesh(hand, urdf):
    """The mesh's collision margin is removed: a flat pad on a flat face reads 0, not -1 mm."""
    case = synthetic.box_case(hand)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        sim.set_state(case.palm2obj, case.joints)
        d = sim.distances(0.01)
        pads = [sim.link_index(n) for n in from_hand_model(hand).pad_links]
        np.testing.assert_allclose(d.distance[pads], 0.0, atol=2e-5)
        pts = np.array([[0.0, 0.0, 0.03], [0.0, 0.0, 0.5]])
        dist, near = sim.surface_points(pts, 0.05)
        np.testing.assert_allclose(dist[0], 0.015, atol=1e-6)
        np.testing.assert_allclose(near[0], [0, 0, 0.015], atol=1e-6)
        assert np.isinf(dist[1]) and np.isnan(near[1]).all()


def _assert_stable_on_target(res, case, spec):
    """Realized, stable, only the pads touching, <= 1 mm deep, contacts within 5 mm."""
    assert res.ok, res.reason
    assert res.stable and res.q > 0
    assert set(res.touching) == set(spec.pad_links)
    assert res.max_penetration <= 1e-3
    err = np.linalg.norm(res.contacts - case.hypothesis.contacts, axis=1)
    assert err.max() < 5e-3


@pytest.mark.parametrize("joint_error", [0.0, 0.05])
def test_box_grasp_realizes(hand, urdf, spec, joint_error):
    case = synthetic.box_case(hand, joint_error=joint_error, rng=np.random.default_rng(1))
    res = _run(case, urdf, spec)
    _assert_stable_on_target(res, case, spec)
    np.testing.assert_allclose(np.abs(res.normals[:, 1]), 1.0, atol=1e-6)  # the box's y faces
    assert len(res.error_trace) >= 1 and res.error_trace[-1] <= res.error_trace[0] + 1e-9


@pytest.mark.parametrize("joint_error", [0.0, 0.05])
def test_sphere_grasp_realizes(hand, urdf, spec, joint_error):
    case = synthetic.sphere_case(hand, subdivisions=3, joint_error=joint_error,
                                 rng=np.random.default_rng(2))
    res = _run(case, urdf, spec)
    _assert_stable_on_target(res, case, spec)
    # realized normals are the sphere's radial directions at the realized points
    radial = res.contacts / np.linalg.norm(res.contacts, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", res.normals, radial) > 0.98).all()


def test_a_pad_on_a_crease_pushes_along_its_own_normal(hand, urdf, spec):
    """Pads resting on the edges of a rhombic prism: Q is computed with the simulator's
    contact normal (the pad's, ±y), not with either face's of the edge (outside the friction
    cone); ``contact_normal: mesh`` reads a face's."""
    case = synthetic.crease_case(hand)
    res = _run(case, urdf, spec)
    assert res.ok and res.stable, res.reason
    assert set(res.touching) == set(spec.pad_links)
    # the pads touch along the edges (z = 0), a few mm from the pad centres
    np.testing.assert_allclose(res.contacts[:, 2], 0.0, atol=1e-4)
    np.testing.assert_allclose(np.abs(res.normals[:, 1]), 1.0, atol=1e-3)
    mesh = _run(case, urdf, spec, RealizeConfig(contact_normal="mesh"))
    assert (np.abs(mesh.normals[:, 1]) < 0.9).all()
    assert not mesh.stable


def test_intersecting_hypothesis_is_rejected(hand, urdf, spec):
    case = synthetic.intersecting_case(hand)
    res = _run(case, urdf, spec)
    assert not res.ok and not res.stable
    assert res.reason.startswith("aligned palm intersects the object: ")
    assert "palm" in res.reason


def test_colliding_finger_is_opened_then_closed(hand, urdf, spec):
    """A finger closed too far penetrates; step 2 opens it, step 3 closes it onto the face."""
    case = synthetic.box_case(hand)
    q = case.hypothesis.joints.copy()
    f3 = spec.fingers[2]
    q[f3.proximal] += 0.15
    q[f3.distal] += 0.05
    h = case.hypothesis
    case = synthetic.Case(case.name, case.vertices, case.faces,
                          Hypothesis(h.contacts, h.contact_normals, h.palm2obj, q),
                          case.joints, case.palm2obj)
    res = _run(case, urdf, spec)
    assert res.opened[2] > 0 and res.opened[0] == 0
    assert res.ok, res.reason
    assert np.linalg.norm(res.contacts - h.contacts, axis=1).max() < 5e-3


def test_realization_is_deterministic(hand, urdf, spec):
    case = synthetic.box_case(hand, joint_error=0.05, rng=np.random.default_rng(4))
    a, b = _run(case, urdf, spec), _run(case, urdf, spec)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.palm2obj, b.palm2obj)
    np.testing.assert_array_equal(a.error_trace, b.error_trace)
    assert a.reason == b.reason


def test_run_walks_rounds_until_one_realizes(hand, urdf, spec):
    bad = synthetic.intersecting_case(hand).hypothesis
    good = synthetic.box_case(hand).hypothesis
    case = synthetic.box_case(hand)
    hyps = [Hypothesis(bad.contacts, bad.contact_normals, bad.palm2obj, bad.joints, round=1,
                       plan_time_s=0.5),
            Hypothesis(good.contacts, good.contact_normals, good.palm2obj, good.joints, round=3,
                       plan_time_s=1.0)]
    c, lam = mass_properties(case.vertices, case.faces)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        run = realize_run(sim, spec, hyps, RealizeConfig(), quality_function(c, lam, 0.5, 8),
                          SurfaceNormals(case.vertices, case.faces))
    assert run.chosen == 1 and run.attempted_rounds == (1, 3)
    assert run.rounds == 4 and run.stable
    assert run.time_s >= 1.0
    assert not run.attempts[0].ok and run.attempts[0].reason


def test_descent_jacobian_matches_the_simulator(hand, urdf, spec):
    """FK velocities of points attached to links equal finite differences of pybullet poses."""
    from fgs.realize.descent import _Objective

    case = synthetic.box_case(hand)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        obj = _Objective(sim, spec, case.palm2obj, case.joints, case.hypothesis.contacts,
                         RealizeConfig())
        rows = np.array([sim.link_index(n) for n in ("f1_distal", "f3_proximal", "palm")])
        x = np.random.default_rng(5).normal(scale=0.01, size=13)
        palm, q = obj.state(x)
        sim.set_state(palm, q)
        f0 = sim.link_frames(list(rows))
        local = np.array([[0.01, 0.02, 0.0], [0.03, 0.0, 0.005], [0.0, 0.0, 0.05]])
        pts = np.einsum("nij,nj->ni", f0[:, :3, :3], local) + f0[:, :3, 3]
        vel = obj.velocities(x, rows, pts)
        h = 1e-5
        for k in range(13):
            xk = x.copy()
            xk[k] += h
            sim.set_state(*obj.state(xk))
            fk = sim.link_frames(list(rows))
            moved = np.einsum("nij,nj->ni", fk[:, :3, :3], local) + fk[:, :3, 3]
            np.testing.assert_allclose((moved - pts) / h, vel[..., k], atol=2e-3)


def _descents(hand, urdf, spec, monkeypatch, case, palm0, stretch=1.0):
    """Run the descent with and without the trust region; ``(trials, results)`` per bound,
    each trial ``(x, f, done)``. ``stretch`` scales every Gauss-Newton direction."""
    import fgs.realize.descent as descent

    trials: list[list] = []
    real, step = descent._Objective.__call__, descent._step

    def recording(self, x):
        ev = real(self, x)
        trials[-1].append((x.copy(), ev.f, ev.done))
        return ev

    monkeypatch.setattr(descent._Objective, "__call__", recording)
    monkeypatch.setattr(descent, "_step", lambda *a: stretch * step(*a))
    out, h = [], case.hypothesis
    local = getattr(h, "local_points", None)
    for bound in (descent.MAX_MOVE, np.inf):
        monkeypatch.setattr(descent, "MAX_MOVE", bound)
        trials.append([])
        with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
            out.append(descent.descend(sim, spec, palm0, case.joints, h.contacts, RealizeConfig(),
                                       local, None if local is None else h.contact_normals))
    return trials, out


def _far_filtered(free, bound):
    """The trials of a descent without the bound less those the bound skips (from a touching
    state, farther than ``bound``); and how many it skips and how many far ones it tries."""
    (cur, cur_f, cur_done), kept, skipped, far_tried = free[0], [free[0][0]], 0, 0
    for x, f, done in free[1:]:
        far = np.abs(x - cur).max() > bound
        if far and cur_done:
            skipped += 1
            assert f >= cur_f  # (were one accepted, the two descents would part here)
            continue
        far_tried += far
        kept.append(x)
        if f < cur_f:
            cur, cur_f, cur_done = x, f, done
    return kept, skipped, far_tried


def test_the_descent_trust_region_skips_far_trials_of_a_touching_hand(hand, urdf, spec,
                                                                      monkeypatch):
    """From a hand that touches without penetrating, trials moving farther than MAX_MOVE are
    not sent to the simulator: the trials left are exactly those of the descent without the
    bound, and so is its result. (Directions stretched 10⁵x stand in for the metres-long ones
    of the catalogue's grasps: the box grasp's first trial then moves 3 m.)"""
    from fgs.realize.descent import MAX_MOVE

    case = synthetic.box_case(hand)
    (capped, free), out = _descents(hand, urdf, spec, monkeypatch, case, case.palm2obj,
                                    stretch=1e5)
    kept, skipped, _ = _far_filtered(free, MAX_MOVE)
    assert skipped > 0 and len(capped) == len(free) - skipped
    for x, (y, _, _) in zip(kept, capped, strict=True):
        np.testing.assert_array_equal(x, y)
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_descent_tries_far_moves_of_a_hand_off_the_object(hand, urdf, spec, monkeypatch):
    """A hand not yet touching (the sphere grasp 3-4 mm and 1.7 deg off) may need a far move:
    the descent takes one of more than MAX_MOVE, with the bound as without it."""
    from fgs.realize.descent import MAX_MOVE

    case = synthetic.sphere_case(hand)
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    palm0 = make_transform(rot_axis_angle(axis, np.asarray(0.03)),
                           np.array([0.003, -0.003, 0.004])) @ case.palm2obj
    (capped, free), out = _descents(hand, urdf, spec, monkeypatch, case, palm0)
    _, skipped, far_tried = _far_filtered(free, MAX_MOVE)
    assert skipped == 0 and far_tried > 0 and len(capped) == len(free)
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)


def test_sphere_case_local_points_are_the_touch_points(hand):
    """The sphere case's sampled finger points lie on the distal links, away from the pad
    centres, and map onto the synthesized contacts at the exact posture."""
    case = synthetic.sphere_case(hand, subdivisions=2)
    h = case.hypothesis
    frames = hand.fk(case.joints[None]).link_frames[0][list(hand.pad_links)]
    world = np.einsum("kij,kj->ki", frames[:, :3, :3], h.local_points) + frames[:, :3, 3]
    world = world @ case.palm2obj[:3, :3].T + case.palm2obj[:3, 3]
    np.testing.assert_allclose(world, h.contacts, atol=1e-6)
    normals = np.einsum("kij,kj->ki", frames[:, :3, :3], h.local_normals)
    np.testing.assert_allclose(normals, -h.contact_normals, atol=1e-4)  # finger faces the sphere
    centre = from_hand_model(hand).pad_centres
    assert (np.linalg.norm(h.local_points - centre, axis=1) > 0.01).all()


@pytest.mark.parametrize("joint_error", [0.0, 0.05])
def test_sampled_tip_points_are_brought_onto_the_contacts(hand, urdf, spec, joint_error):
    """contact_point: sampled on a grasp made with the tip rounds: stable, and the sampled
    finger points end on the synthesized contacts."""
    case = synthetic.sphere_case(hand, subdivisions=3, joint_error=joint_error,
                                 rng=np.random.default_rng(2))
    res = _run(case, urdf, spec, RealizeConfig(contact_point="sampled"))
    assert res.ok, res.reason
    assert res.stable and set(res.touching) == set(spec.pad_links)
    np.testing.assert_array_equal(res.local_points, case.hypothesis.local_points)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        sim.set_state(res.palm2obj, res.joints)
        frames = sim.link_frames([sim.link_index(n) for n in spec.pad_links])
    pts = np.einsum("kij,kj->ki", frames[:, :3, :3], res.local_points) + frames[:, :3, 3]
    assert np.linalg.norm(pts - case.hypothesis.contacts, axis=1).max() < 5e-3
    assert np.linalg.norm(res.contacts - case.hypothesis.contacts, axis=1).max() < 5e-3


def test_touch_mode_ignores_sampled_points(hand, urdf, spec):
    case = synthetic.sphere_case(hand, subdivisions=3)
    h = case.hypothesis
    bare = synthetic.Case(case.name, case.vertices, case.faces,
                          Hypothesis(h.contacts, h.contact_normals, h.palm2obj, h.joints),
                          case.joints, case.palm2obj)
    touch = RealizeConfig(contact_point="touch")
    a, b = _run(case, urdf, spec, touch), _run(bare, urdf, spec, touch)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.error_trace, b.error_trace)


def test_sampled_realization_is_deterministic(hand, urdf, spec):
    case = synthetic.sphere_case(hand, subdivisions=3, joint_error=0.05,
                                 rng=np.random.default_rng(7))
    cfg = RealizeConfig(contact_point="sampled")
    a, b = _run(case, urdf, spec, cfg), _run(case, urdf, spec, cfg)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.palm2obj, b.palm2obj)
    assert a.reason == b.reason


def test_hypotheses_carry_their_samples_contact_points():
    from types import SimpleNamespace

    from fgs.realize.core import hypotheses_of

    lp = np.arange(2 * 9, dtype=float).reshape(2, 3, 3)
    reach = SimpleNamespace(local_points=lp, local_normals=-lp)
    eye = np.eye(4)

    def rnd(sample, reason=""):
        return SimpleNamespace(contacts=np.zeros((3, 3)), contact_normals=np.eye(3), palm2obj=eye,
                               joints=np.zeros(8), reason=reason, time_s=0.1, sample=sample)

    run = SimpleNamespace(rounds=[rnd(0, "no_force_closure"), rnd(1), rnd(-1)])
    hyps, total, _ = hypotheses_of(run, reach)
    assert total == 3 and [h.round for h in hyps] == [1, 2]
    np.testing.assert_array_equal(hyps[0].local_points, lp[1])
    np.testing.assert_array_equal(hyps[0].local_normals, -lp[1])
    assert hyps[1].local_points is None  # no sample
    assert all(h.local_points is None for h in hypotheses_of(run)[0])
    none = SimpleNamespace(local_points=None, local_normals=None)  # a pad_centre reach set
    assert all(h.local_points is None for h in hypotheses_of(run, none)[0])


def test_align_backoff_withdraws_an_intersecting_palm(hand, urdf, spec):
    """align_backoff: the palm pushed 90 mm into the box withdraws along its approach axis in
    2 mm steps until free, and the round goes on from there."""
    case = synthetic.intersecting_case(hand)
    res = _run(case, urdf, spec, RealizeConfig(align_backoff=0.1))
    assert not res.reason.startswith("aligned palm intersects")
    moved = case.hypothesis.palm2obj[:3, 3] - res.stage_palm[0][:3, 3]
    approach = case.hypothesis.palm2obj[:3, 2]
    np.testing.assert_allclose(np.cross(moved, approach), 0.0, atol=1e-9)
    steps = (moved @ approach) / 0.002
    assert 1 <= steps <= 50 and abs(steps - round(steps)) < 1e-6


@pytest.mark.parametrize("keep", [True, False])
def test_a_descent_that_loses_the_grasp_keeps_the_closed_hand(hand, urdf, spec, keep,
                                                              monkeypatch):
    """With realize.keep_closed a descent that ends with a pad off the object (here: forced,
    by a descent that withdraws the palm 5 cm) returns the stable closed hand of step 3."""
    import dataclasses

    import fgs.realize.core as core

    def withdrawing(world, spec_, palm, q, targets, cfg, *args):
        away = palm.copy()
        away[:3, 3] -= 0.05 * palm[:3, 2]
        return away, q, np.zeros(1)

    monkeypatch.setattr(core, "descend", withdrawing)
    case = synthetic.box_case(hand)
    res = _run(case, urdf, spec, dataclasses.replace(RealizeConfig(), keep_closed=keep))
    if keep:
        _assert_stable_on_target(res, case, spec)
        np.testing.assert_allclose(res.stage_palm[-1], res.palm2obj)
    else:
        assert not res.stable and res.reason.startswith("pad off the object after descent")


def test_the_descent_states_are_its_state_row_by_row(hand, urdf, spec):
    """The batched palm poses and joints of the Jacobian's 14 states are those of
    :meth:`_Objective.state`, value for value, at zero rotation and far from it."""
    from fgs.realize.descent import _Objective

    case = synthetic.box_case(hand)
    rng = np.random.default_rng(11)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        obj = _Objective(sim, spec, case.palm2obj, case.joints, case.hypothesis.contacts,
                         RealizeConfig())
        for scale in (1e-6, 1e-2, 1.0):
            xs = rng.normal(scale=scale, size=(14, 13))
            xs[0, :3] = 0.0
            palms, q = obj.states(xs)
            for k, x in enumerate(xs):
                p, qk = obj.state(x)
                np.testing.assert_array_equal(palms[k], p)
                np.testing.assert_array_equal(q[k], qk)


def test_link_frames_are_those_of_the_current_state(hand, urdf, spec):
    """Frames asked for by rows are the rows of all frames, and a new state gives new ones."""
    case = synthetic.box_case(hand)
    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        sim.set_state(case.palm2obj, case.joints)
        every = sim.link_frames()
        np.testing.assert_array_equal(sim.link_frames([3, 0]), every[[3, 0]])
        moved = case.palm2obj.copy()
        moved[0, 3] += 0.01
        sim.set_state(moved, case.joints)
        shift = sim.link_frames()[:, :3, 3] - every[:, :3, 3]
        np.testing.assert_allclose(shift, np.tile([0.01, 0.0, 0.0], (len(every), 1)), atol=1e-7)


def test_the_descent_does_not_try_steps_below_its_floor(hand, urdf, spec, monkeypatch):
    """No trial of the line search moves less than MIN_MOVE from the accepted point; without
    the floor the same descent does try such steps (17 of the 29 trials of a sphere grasp
    turned 2.9 deg away)."""
    import fgs.realize.descent as descent

    case = synthetic.sphere_case(hand)
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    palm0 = make_transform(rot_axis_angle(axis, np.asarray(0.05)),
                           np.array([0.002, 0.001, -0.002])) @ case.palm2obj
    real = descent._Objective.__call__

    def moves(floor):
        monkeypatch.setattr(descent, "MIN_MOVE", floor)
        seen, cur = [], {}

        def recording(self, x):
            ev = real(self, x)
            if "x" in cur:
                seen.append(float(np.abs(x - cur["x"]).max()))
            if "f" not in cur or ev.f < cur["f"]:
                cur.update(x=x.copy(), f=ev.f)
            return ev

        monkeypatch.setattr(descent._Objective, "__call__", recording)
        with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
            descent.descend(sim, spec, palm0, case.joints, case.hypothesis.contacts,
                            RealizeConfig())
        return np.array(seen)

    floor = descent.MIN_MOVE
    floored, free = moves(floor), moves(0.0)
    assert floored.size and (floored >= floor).all()
    assert (free < floor).any()


def _sunk_box(hand, sink: float = 0.0003):
    """The box grasp with the box widened so that every pad starts ``sink`` m inside it."""
    case = synthetic.box_case(hand)
    v = case.vertices.copy()
    width = np.ptp(v[:, 1])
    v[:, 1] *= (width + 2 * sink) / width
    return synthetic.Case(case.name, v, case.faces, case.hypothesis, case.joints, case.palm2obj)


def test_pads_are_opened_first_and_kept_only_when_that_fails(hand, urdf, spec, monkeypatch):
    """Pads 0.3 mm inside the object (the plan lets them rest up to 0.5 mm deep) are opened
    and re-closed first, as the paper does; that grasp holds, so it is the result. When the
    re-closed hand does not hold, the hypothesis is realized again with the pads kept in place,
    and that attempt is taken; with ``keep_depth`` 0 it is not tried."""
    import dataclasses

    import fgs.realize.core as core

    case = _sunk_box(hand)
    first = _run(case, urdf, spec)
    assert first.stable and (first.opened > 0).all()
    kept_only = _run(case, urdf, spec, RealizeConfig(pad_open_depth=0.0005))
    assert kept_only.stable and not kept_only.opened.any()

    real = core._close_and_descend
    calls = []

    def failing_first(*args, **kw):
        out = real(*args, **kw)
        calls.append(out)
        return dataclasses.replace(out, stable=False, reason="forced") if len(calls) == 1 else out

    monkeypatch.setattr(core, "_close_and_descend", failing_first)
    res = _run(case, urdf, spec)
    assert len(calls) == 2 and res.stable and not res.opened.any()
    np.testing.assert_array_equal(res.joints, kept_only.joints)
    np.testing.assert_array_equal(res.palm2obj, kept_only.palm2obj)
    calls.clear()
    off = _run(case, urdf, spec, RealizeConfig(keep_depth=0.0))
    assert len(calls) == 1 and off.reason == "forced"


def test_the_line_models_q_is_computed_where_the_point_models_is_0(hand, urdf, spec):
    """With contact_extent point the line model's Q is computed where the point model's Q is 0,
    the only place its verdict can differ: a quality that calls every three-contact set 0 leaves
    the box grasp unstable by the point model and stable by the line model, its Q recorded."""
    case = synthetic.box_case(hand)
    c, lam = mass_properties(case.vertices, case.faces)
    real = quality_function(c, lam, 0.5, 8)
    sizes = []

    def quality(positions, outward):
        sizes.append(len(positions))
        return 0.0 if len(positions) == 3 else real(positions, outward)

    with Simulator(urdf, JOINT_NAMES, case.vertices, case.faces) as sim:
        r = realize_hypothesis(sim, spec, case.hypothesis, RealizeConfig(), quality,
                               SurfaceNormals(case.vertices, case.faces))
    assert r.ok and r.q == r.q_point == 0.0 and not r.stable
    assert r.q_line > 0 and r.stable_with("line") and not r.stable_with("point")
    assert max(sizes) > 3


def test_the_line_models_verdict_without_its_q():
    """Where the line model's Q was not computed (NaN) its verdict is the point model's when
    that one is positive, for a realized (ok) grasp only; with the point model's Q at 0 and no
    line Q it is not recorded (None)."""
    from functools import partial
    from types import SimpleNamespace as NS

    from fgs.realize.core import Realization

    def says(ok, q_point, q_line=float("nan")):
        return partial(Realization.stable_with, NS(ok=ok, q_point=q_point, q_line=q_line))

    assert says(True, 0.01)("line") is True and says(False, 0.01)("line") is False
    assert says(True, 0.0)("line") is None and says(True, 0.0, 0.02)("line") is True
    assert says(False, 0.0, 0.02)("line") is False and says(True, 0.01)("point") is True
    assert says(True, float("nan"))("point") is None


def test_line_contacts_of_flush_pads_and_the_point_model(hand, urdf, spec):
    """The box case's pads lie on its faces: with contact_extent line each touches along a
    segment across the pad (its ends on the face, at most the pad's width apart; the thumb
    flush, over the whole width, the spread fingers tilted a few degrees) and Q is at
    least the point model's; with point, Q is the point model's, and the line model's Q, which
    cannot change the verdict where the point model's is positive, is not computed (NaN; its
    verdict is the point model's). Both record the segments."""
    case = synthetic.box_case(hand)
    line = _run(case, urdf, spec, RealizeConfig(contact_extent="line"))
    point = _run(case, urdf, spec, RealizeConfig(contact_extent="point"))
    assert line.stable and point.stable
    assert line.q == line.q_line >= line.q_point > 0
    assert point.q == point.q_point == pytest.approx(line.q_point)
    assert np.isnan(point.q_line) and point.stable_with("line") and point.stable_with("point")
    assert line.stable_with("line") and line.stable_with("point")
    np.testing.assert_allclose(point.contact_ends, line.contact_ends)
    length = np.linalg.norm(line.contact_ends[:, 1] - line.contact_ends[:, 0], axis=1)
    assert (length > 0).all() and (length <= hand.pad.width + 1e-9).all()
    assert length.max() == pytest.approx(hand.pad.width)
    for f in range(3):  # the ends lie on the face the contact is on
        n = line.normals[f]
        np.testing.assert_allclose((line.contact_ends[f] - line.contacts[f]) @ n, 0.0, atol=2e-4)
