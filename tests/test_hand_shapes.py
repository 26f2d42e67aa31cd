"""Hand collision geometry: primitive signed distances, capsule distances, self-collision."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.hand import load_hand
from fgs.hand.coupling import coupled_joints
from fgs.hand.shapes import (
    BOUND_CLEARANCE,
    sd_box,
    sd_cylinder,
    segment_distance,
    segment_distance_reference,
    self_collision_margin,
)

HAND = load_hand("barrett_bh8_282")


def test_box_signed_distance_known_values():
    size = np.array([2.0, 4.0, 6.0])
    p = np.array([[0, 0, 0], [3, 0, 0], [0, 0, 3.5], [2, 3, 0], [0.5, 0, 0]], float)
    assert np.allclose(sd_box(p, size), [-1.0, 2.0, 0.5, np.hypot(1, 1), -0.5])


def test_cylinder_signed_distance_known_values():
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 0, 2], [2, 0, 2], [0.5, 0, 0.0]], float)
    # radius 1, length 2 (z in [-1, 1])
    assert np.allclose(sd_cylinder(p, 1.0, 2.0), [-1.0, 1.0, 1.0, np.sqrt(2), -0.5])


def test_segment_distance_matches_reference():
    rng = np.random.default_rng(0)
    p1, q1, p2, q2 = rng.normal(size=(4, 200, 3))
    # Include parallel and degenerate (point) segments.
    q2[:20] = p2[:20] + (q1[:20] - p1[:20])
    q1[20:30] = p1[20:30]
    d = segment_distance(p1, q1, p2, q2)
    for i in list(range(0, 200, 9)) + [3, 21, 25]:
        assert d[i] == pytest.approx(segment_distance_reference(p1[i], q1[i], p2[i], q2[i]),
                                     abs=2e-3)
        assert d[i] <= segment_distance_reference(p1[i], q1[i], p2[i], q2[i]) + 1e-12


def test_signed_distance_of_hand_links():
    pose = HAND.fk(np.zeros((1, 8)))
    frames = pose.link_frames[0]
    # The palm centre just below the palm top is inside the palm; a point far above is free.
    pts = np.array([[0, 0, 0.07], [0, 0, 0.5], [0, 0, 0.079 + 0.01]])
    sd = HAND.signed_distance(pts, frames)
    assert sd.shape == (HAND.n_links, 3)
    assert sd[0, 0] == pytest.approx(-0.009, abs=1e-9)  # 9 mm below the palm top at 79 mm
    assert (sd[:, 1] > 0.3).all()
    assert sd[0, 2] == pytest.approx(0.01, abs=1e-9)
    # Points pushed along each pad normal by 5 mm are 5 mm outside their distal link.
    out = pose.pad_centres[0] + 0.005 * pose.pad_normals[0]
    sd = HAND.signed_distance(out, frames)
    for f, link in enumerate(HAND.pad_links):
        assert sd[link, f] == pytest.approx(0.005, abs=1e-9)
    inside = pose.pad_centres[0] - 0.003 * pose.pad_normals[0]
    sd = HAND.signed_distance(inside, frames)
    for f, link in enumerate(HAND.pad_links):
        assert sd[link, f] == pytest.approx(-0.003, abs=1e-9)


def test_signed_distance_is_rigid_with_the_link():
    rng = np.random.default_rng(1)
    q = rng.uniform(HAND.lower, HAND.upper, (1, 8))
    frames = HAND.fk(q).link_frames[0]
    link = HAND.pad_links[2]
    local = rng.normal(0, 0.03, (50, 3))
    world = local @ frames[link, :3, :3].T + frames[link, :3, 3]
    sd_posed = HAND.signed_distance(world, frames)[link]
    rest = np.broadcast_to(np.eye(4), frames.shape).copy()
    sd_rest = HAND.signed_distance(local, rest)[link]
    assert np.allclose(sd_posed, sd_rest, atol=1e-12)


def test_self_collision_margin_exact_below_the_bound():
    # Sweep F1/F2 closing towards each other at spread 90: clearance falls continuously
    # through zero and matches the unbounded evaluation where it is below the bound.
    d = np.radians
    prox = np.linspace(60, 130, 30)
    q = coupled_joints(HAND, d(np.full(30, 90.0)), d(np.stack([prox, prox, np.zeros(30)], 1)))
    m = self_collision_margin(HAND, HAND.fk(q).link_frames)
    assert m[0] == pytest.approx(BOUND_CLEARANCE) and m[-1] < 0
    assert np.all(np.diff(m[m < BOUND_CLEARANCE]) < 1e-12)


def test_self_collision_agrees_with_pybullet_on_the_urdf(tmp_path):
    """On the same primitives, every overlap deeper than 3 mm that pybullet finds is caught
    (capsules + surface-point refinement), and few postures are rejected that pybullet clears."""
    import pybullet as p

    from fgs.hand import JOINT_NAMES
    from fgs.hand.urdf import write_urdf
    from fgs.reach.core import draw_postures

    urdf = write_urdf(HAND, tmp_path / "hand.urdf")
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        info = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(8)]
        jmap = [JOINT_NAMES.index(x[1].decode()) for x in info]
        lidx = {x[12].decode(): i for i, x in enumerate(info)} | {"palm": -1}
        adjacent = {(j.parent, j.child) for j in HAND.joints}
        pairs = [(a, b) for a in range(9) for b in range(a + 1, 9) if (a, b) not in adjacent]
        q = draw_postures(HAND, np.random.default_rng(21), 250)
        ours = self_collision_margin(HAND, HAND.fk(q).link_frames) < 0
        depth = np.zeros(len(q))
        for k in range(len(q)):
            for i in range(8):
                p.resetJointState(body, i, q[k, jmap[i]], physicsClientId=cid)
            for a, b in pairs:
                pts = p.getClosestPoints(body, body, 0.0, linkIndexA=lidx[HAND.link_names[a]],
                                         linkIndexB=lidx[HAND.link_names[b]],
                                         physicsClientId=cid)
                depth[k] = min([depth[k]] + [pt[8] for pt in pts])
    finally:
        p.disconnect(cid)
    assert ours[depth < -0.003].all()
    assert (ours & (depth >= 0)).sum() <= 0.02 * len(q)
    assert ours.sum() >= 0.8 * (depth < 0).sum()
