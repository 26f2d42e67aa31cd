"""Reachability manifold: sampling rules, the 6-number code, ReachIndex, artifact, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fgs.artifacts import reach as artifact
from fgs.artifacts.core import InputRef, Provenance
from fgs.cli import main
from fgs.errors import ArtifactError, NoResultError
from fgs.geometry.transforms import rot_axis_angle
from fgs.hand import load_hand
from fgs.hand.coupling import reachable_by_drive
from fgs.hand.model import hand_path
from fgs.reach.code import code_of, contact_code, contact_code_reference
from fgs.reach.config import ReachConfig
from fgs.reach.core import (
    REASONS,
    build_reach_set,
    classify,
    draw_postures,
    facing_cosines,
    pair_distances,
)
from fgs.reach.query import ReachIndex, complete_residual_reference

HAND = load_hand("barrett_bh8_282")
# The pad-centre model of docs/CONVENTIONS.md §4: stored pads are then exactly the FK pad centres.
CFG = ReachConfig(samples=3000, batch=2048, contact_region="pad_centre")


@pytest.fixture(scope="module")
def reach_set():
    return build_reach_set(HAND, CFG, np.random.default_rng(11))


def test_drawn_postures_are_drive_reachable():
    q = draw_postures(HAND, np.random.default_rng(0), 5000)
    assert reachable_by_drive(HAND, q).all()
    # Distal uniform in [proximal/3, limit]: both ends of the range are visited.
    prox, dist = q[:, 1], q[:, 2]
    frac = (dist - prox / 3) / (HAND.upper[2] - prox / 3)
    assert frac.min() < 0.01 and frac.max() > 0.99
    assert q[:, 0].min() < 0.01 and q[:, 0].max() > np.pi - 0.01


def test_accepted_samples_obey_every_rule(reach_set):
    rs = reach_set
    assert rs.n_samples == CFG.samples and rs.joints.shape == (CFG.samples, 8)
    assert reachable_by_drive(HAND, rs.joints).all()
    # Pads face each other: each normal points into the triangle of pad centres.
    assert (facing_cosines(rs.pad_centres, rs.pad_normals) > 0).all()
    c = rs.pad_centres
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert (np.linalg.norm(c[:, i] - c[:, j], axis=1) >= CFG.min_pad_distance).all()
    assert not HAND.self_collision(HAND.fk(rs.joints).link_frames).any()
    # Stored pads are the FK of the stored joints; codes are the code of the pads.
    pose = HAND.fk(rs.joints)
    assert np.allclose(pose.pad_centres, rs.pad_centres) and np.allclose(pose.pad_normals,
                                                                         rs.pad_normals)
    assert np.allclose(rs.codes, code_of(rs.code, rs.pad_centres, rs.pad_normals, 0.1))
    assert rs.drawn == rs.n_samples + sum(rs.rejected.values())
    assert set(rs.rejected) == set(REASONS[1:]) and 0 < rs.acceptance_rate < 1


def test_classify_reasons_on_known_postures():
    d = np.radians
    from fgs.hand.coupling import coupled_joints

    q = np.concatenate([
        coupled_joints(HAND, d([0.0]), d([[60.0, 60.0, 60.0]])),  # a pinch: accepted
        coupled_joints(HAND, d([0.0]), d([[0.0, 0.0, 140.0]])),  # F3 curled back: faces away
    ])
    reason, _, _ = classify(HAND, q, CFG)
    assert [REASONS[r] for r in reason] == ["accepted", "not_facing"]


def test_classify_reason_is_the_first_failed_test():
    q = draw_postures(HAND, np.random.default_rng(8), 4000)
    reason, c, n = classify(HAND, q, CFG)
    close = pair_distances(c).min(axis=1) < CFG.min_pad_distance
    away = facing_cosines(c, n).min(axis=1) <= CFG.facing_min_cos
    hit = HAND.self_collision(HAND.fk(q).link_frames)
    expect = np.where(close, 1, np.where(away, 2, np.where(hit, 3, 0)))
    assert np.array_equal(reason, expect)
    assert np.bincount(reason, minlength=4).min() > 0  # every reason occurs


def test_code_matches_reference_and_is_rigid_invariant():
    rng = np.random.default_rng(5)
    p = rng.normal(size=(20, 3, 3)) * 0.05
    n = rng.normal(size=(20, 3, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    code = contact_code(p, n, 0.1)
    for b in range(3):
        assert np.allclose(code[b], contact_code_reference(p[b], n[b], 0.1))
    rot = rot_axis_angle(np.array([0.3, -0.5, 0.8]), np.asarray(1.1))
    t = np.array([0.4, -1.0, 2.0])
    assert np.allclose(contact_code(p @ rot.T + t, n @ rot.T, 0.1), code, atol=1e-12)
    # Flipping every normal (pad vs object normals) leaves the code unchanged.
    assert np.allclose(contact_code(p, -n, 0.1), code)


def test_residual_zero_on_own_code_and_grows_with_perturbation(reach_set):
    index = ReachIndex(reach_set)
    sel = np.arange(0, reach_set.n_samples, 97)
    # A sample's own pads moved rigidly anywhere (and given outward object normals = -pad).
    rot = rot_axis_angle(np.array([1.0, 2.0, 0.5]), np.asarray(0.7))
    pos = reach_set.pad_centres[sel] @ rot.T + np.array([0.2, 0.1, -0.3])
    nrm = -(reach_set.pad_normals[sel] @ rot.T)
    r, idx = index.query(pos, nrm)
    assert np.allclose(r, 0, atol=1e-9)
    assert np.allclose(index.codes(pos, nrm), reach_set.codes[idx])
    np.testing.assert_array_equal(index.nearest(pos, nrm, 3)[:, 0], idx)
    j = index.joints(idx)
    c, n = index.pad_poses(idx)
    assert j.shape == (len(sel), 8) and c.shape == n.shape == (len(sel), 3, 3)
    # Stretching one pair distance moves the code away; R grows with the stretch (scale 0.1 m).
    base = reach_set.pad_centres[sel[:10]]
    residuals = []
    for eps in (0.0, 0.05, 0.2, 1.0):
        pp = base.copy()
        pp[:, 2] += eps * (pp[:, 2] - pp[:, 0])
        residuals.append(index.query(pp, -reach_set.pad_normals[sel[:10]])[0].mean())
    assert residuals[0] == pytest.approx(0, abs=1e-9)
    assert residuals[1] > 0 and np.all(np.diff(residuals) > 0)


def test_query_matches_brute_force(reach_set):
    index = ReachIndex(reach_set)
    rng = np.random.default_rng(3)
    codes = reach_set.codes[rng.integers(0, reach_set.n_samples, 40)] + rng.normal(0, 0.05,
                                                                                   (40, 1))
    r, idx = index.query_codes(codes)
    brute = np.linalg.norm(codes[:, None] - reach_set.codes[None], axis=-1)
    assert np.allclose(r, brute.min(axis=1)) and np.array_equal(idx, brute.argmin(axis=1))
    cap = float(np.median(r))
    rc, ic = index.query_codes(codes, upper_bound=cap)
    near = r < cap
    assert np.allclose(rc[near], r[near]) and np.array_equal(ic[near], idx[near])
    assert np.all(rc[~near] == cap) and np.all(ic[~near] == -1)


def test_complete_residual_matches_reference_and_is_zero_on_a_sample(reach_set):
    """The least complete-code distance among the nearest samples by the paper's code: the
    kd-tree kernel against the brute-force scalar reference; a sample's own pads give 0
    whatever rigid motion moves them, and perturbed pads more."""
    index = ReachIndex(reach_set)
    rng = np.random.default_rng(4)
    sel = rng.integers(0, reach_set.n_samples, 12)
    rot = rot_axis_angle(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 1.1)
    pads = reach_set.pad_centres[sel] @ rot.T + np.array([0.2, -0.1, 0.05])
    out = -(reach_set.pad_normals[sel] @ rot.T)  # object normals point out, against the pads
    assert np.allclose(index.complete_residual(pads, out), 0, atol=1e-9)
    moved = pads + rng.normal(0, 0.01, pads.shape)
    tilted = out + rng.normal(0, 0.2, out.shape)
    tilted /= np.linalg.norm(tilted, axis=-1, keepdims=True)
    got = index.complete_residual(moved, tilted, pool=8)
    want = [complete_residual_reference(index, moved[i], tilted[i], pool=8) for i in range(12)]
    assert np.allclose(got, want, atol=1e-12) and np.all(got > 0)
    # a larger pool can only find a nearer sample; the paper's R does not bound it either way
    assert np.all(index.complete_residual(moved, tilted, pool=64) <= got + 1e-12)
    assert index.complete_residual(np.zeros((0, 3, 3)), np.zeros((0, 3, 3))).shape == (0,)


def test_determinism():
    cfg = ReachConfig(samples=500, batch=700, pinch_rounds=2, pinch_targets=200)
    a = build_reach_set(HAND, cfg, np.random.default_rng(4))
    b = build_reach_set(HAND, cfg, np.random.default_rng(4))
    assert np.array_equal(a.joints, b.joints) and a.rejected == b.rejected
    c = build_reach_set(HAND, cfg, np.random.default_rng(5))
    assert not np.array_equal(a.joints, c.joints)


def test_no_result_when_nothing_is_accepted():
    cfg = ReachConfig(samples=10, batch=100, min_pad_distance=5.0, max_draws=300)
    with pytest.raises(NoResultError, match="only 0 of 10 postures accepted in 300 draws"):
        build_reach_set(HAND, cfg, np.random.default_rng(0))


def test_artifact_round_trip_and_staleness(tmp_path, reach_set):
    hand_file = tmp_path / "hand.yaml"
    hand_file.write_text(hand_path("barrett_bh8_282").read_text())
    prov = Provenance(stage="reach", seed=1, inputs=(InputRef.of("hand", hand_file),))
    out = artifact.write(tmp_path / "reach.h5", reach_set, prov)
    back, p = artifact.read(out)
    assert np.array_equal(back.joints, reach_set.joints)
    assert np.array_equal(back.codes, reach_set.codes)
    assert back.rejected == reach_set.rejected and back.drawn == reach_set.drawn
    assert back.hand == "barrett_bh8_282" and p.input("hand") is not None
    s = artifact.summary(out)
    assert s["n_samples"] == reach_set.n_samples and s["hand"] == "barrett_bh8_282"
    assert s["acceptance_rate"] == pytest.approx(reach_set.acceptance_rate)
    hand_file.write_text(hand_file.read_text() + "\n# edited\n")
    with pytest.raises(ArtifactError, match="stale"):
        artifact.read(out)


def test_cli_reach_inspect_and_record(tmp_path, capsys):
    out = tmp_path / "reach.h5"
    rrd = tmp_path / "reach.rrd"
    assert main(["reach", "--samples", "300", "-o", str(out), "--record", str(rrd),
                 "--set", "reach.batch=1000"]) == 0
    assert out.is_file() and rrd.is_file() and rrd.stat().st_size > 0
    capsys.readouterr()
    assert main(["inspect", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_samples"] == 300 + info["fitted"] and info["hand"] == "barrett_bh8_282"
    assert 0 < info["acceptance_rate"] <= 1
    assert main(["reach", "--hand", "nope", "--samples", "10", "-o", str(tmp_path / "x.h5")]) == 2
    assert "unknown hand 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("region", ["pad", "pad_and_tip"])
def test_contacts_on_the_finger_surface(region):
    from fgs.reach.core import draw_contacts

    rng = np.random.default_rng(9)
    pts, nrm = draw_contacts(HAND, rng, 400, region)
    assert pts.shape == nrm.shape == (400, 3, 3)
    assert np.allclose(np.linalg.norm(nrm, axis=-1), 1)
    rest = np.broadcast_to(np.eye(4), (HAND.n_links, 4, 4)).copy()
    link = HAND.pad_links[0]
    flat = pts.reshape(-1, 3)
    # On the distal link's collision surface, and the normal points out of it.
    assert np.abs(HAND.signed_distance(flat, rest)[link]).max() < 1e-9
    out = HAND.signed_distance(flat + 0.002 * nrm.reshape(-1, 3), rest)[link]
    assert np.allclose(out, 0.002, atol=1e-9)
    face_normal = HAND.pad.face2link[:3, 1]
    on_tip = np.abs(nrm.reshape(-1, 3) @ face_normal - 1) > 1e-9
    assert on_tip.any() == (region == "pad_and_tip")


def test_pad_and_tip_set_round_trip(tmp_path):
    # with a round of tip-pinch samples: the fitted ones obey the same FK and tests
    cfg = ReachConfig(samples=800, batch=1000, contact_region="pad_and_tip", pinch_rounds=1,
                      pinch_targets=300)
    rs = build_reach_set(HAND, cfg, np.random.default_rng(6))
    assert rs.fitted > 0
    assert rs.contact_region == "pad_and_tip" and rs.local_points.shape == (800 + rs.fitted, 3, 3)
    frames = HAND.fk(rs.joints).link_frames[:, list(HAND.pad_links)]  # (K, 3, 4, 4)
    pts = np.einsum("kfij,kfj->kfi", frames[..., :3, :3], rs.local_points) + frames[..., :3, 3]
    assert np.allclose(pts, rs.pad_centres)
    assert (facing_cosines(rs.pad_centres, rs.pad_normals) > 0).all()
    out = artifact.write(tmp_path / "r.h5", rs, Provenance(stage="reach"))
    back, _ = artifact.read(out)
    assert back.contact_region == "pad_and_tip"
    assert np.array_equal(back.local_normals, rs.local_normals)
    assert back.fitted == rs.fitted
    assert artifact.summary(out)["contact_region"] == "pad_and_tip"
    assert artifact.summary(out)["fitted"] == rs.fitted
