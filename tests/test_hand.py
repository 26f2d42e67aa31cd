"""Hand model: loading/validation, FK (table, pybullet, mirror symmetry), coupling, URDF, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from fgs.cli import main
from fgs.errors import InputError
from fgs.geometry.transforms import apply
from fgs.hand import JOINT_NAMES, load_hand
from fgs.hand.coupling import (
    breakaway_state,
    coupled_joints,
    finger_drive,
    joints_from_parts,
    reachable_by_drive,
)
from fgs.hand.kinematics import fk_reference
from fgs.hand.model import HANDS_DIR, parse_hand

HAND = load_hand("barrett_bh8_282")
D = np.radians


def _random_joints(rng, k):
    return rng.uniform(HAND.lower, HAND.upper, size=(k, 8))


def test_model_structure():
    assert HAND.joint_names == JOINT_NAMES
    assert HAND.n_links == 9 and HAND.link_names[0] == "palm"
    assert [HAND.link_names[i] for i in HAND.pad_links] == ["f1_distal", "f2_distal", "f3_distal"]
    assert np.allclose(np.degrees(HAND.upper), [180, 140, 48, 180, 140, 48, 140, 48])
    assert np.allclose(HAND.lower, 0)


# FACTS.md §5 (CAD geometry, coupled distal), mm, palm frame: (finger, spread, proximal) ->
# (flexion axis, distal axis, point (u 50, v 9.5) on the inner face, tip extreme (u 59, v 0)).
FK_TABLE = [
    ("f1", 0, 0, (-25.0, -50.0, 75.4), (-25.0, -119.9, 78.4), (-24.4, -152.2, 117.8),
     (-24.4, -165.2, 116.3)),
    ("f1", 0, 60, (-25.0, -50.0, 75.4), (-25.0, -82.4, 137.5), (-24.4, -49.2, 176.1),
     (-24.4, -52.9, 188.6)),
    ("f1", 90, 90, (-75.0, 0, 75.4), (-72.0, 0, 145.3), (-21.8, -0.6, 153.6),
     (-16.6, -0.6, 165.6)),
    ("f1", 0, 140, (-25.0, -50.0, 75.4), (-25.0, 5.5, 118.1), (-24.4, 32.9, 75.2),
     (-24.4, 46.0, 75.2)),
    ("f3", 0, 0, (0, 50.0, 75.4), (0, 119.9, 78.4), (-0.6, 152.2, 117.8), (-0.6, 165.2, 116.3)),
    ("f3", 0, 60, (0, 50.0, 75.4), (0, 82.4, 137.5), (-0.6, 49.2, 176.1), (-0.6, 52.9, 188.6)),
    ("f3", 0, 140, (0, 50.0, 75.4), (0, -5.5, 118.1), (-0.6, -32.9, 75.2), (-0.6, -46.0, 75.2)),
]


@pytest.mark.parametrize("row", FK_TABLE, ids=lambda r: f"{r[0]}-s{r[1]}-p{r[2]}")
def test_fk_reproduces_facts_table(row):
    finger, spread, prox, flex, dist, tool, tip = row
    q = coupled_joints(HAND, D([spread]), D([[prox, prox, prox]]))
    frames = HAND.fk(q).link_frames[0]
    names = HAND.link_names
    prox_frame = frames[names.index(f"{finger}_proximal")]
    dist_frame = frames[names.index(f"{finger}_distal")]
    face = dist_frame @ HAND.pad.face2link
    got = np.concatenate([prox_frame[None, :3, 3], dist_frame[None, :3, 3],
                          apply(face, np.array([[0.05, 0.0095, 0], [0.059, 0, 0]]))]) * 1000
    # 4 mm: the table carries the CAD's -0.6 mm finger mid-plane offset, which we drop.
    assert np.abs(got - np.array([flex, dist, tool, tip])).max() < 4.0


def test_fk_matches_scalar_reference():
    rng = np.random.default_rng(1)
    q = _random_joints(rng, 5)
    frames = HAND.fk(q).link_frames
    for k in range(5):
        ref = fk_reference(HAND, q[k])
        assert np.allclose(frames[k], np.stack(ref), atol=1e-12)


def test_fk_equals_pybullet_on_generated_urdf(tmp_path):
    import pybullet as p

    from fgs.hand.urdf import write_urdf

    urdf = write_urdf(HAND, tmp_path / "hand.urdf")
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        n = p.getNumJoints(body, physicsClientId=cid)
        assert n == 8
        info = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(n)]
        jmap = [JOINT_NAMES.index(inf[1].decode()) for inf in info]
        lmap = [HAND.link_names.index(inf[12].decode()) for inf in info]
        for i, inf in enumerate(info):
            assert inf[8] == pytest.approx(HAND.lower[jmap[i]])
            assert inf[9] == pytest.approx(HAND.upper[jmap[i]])
        rng = np.random.default_rng(2)
        q = _random_joints(rng, 12)
        frames = HAND.fk(q).link_frames
        worst = 0.0
        for k in range(len(q)):
            for i in range(n):
                p.resetJointState(body, i, q[k, jmap[i]], physicsClientId=cid)
            for i in range(n):
                st = p.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
                rot = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
                want = frames[k, lmap[i]]
                worst = max(worst, np.abs(np.array(st[4]) - want[:3, 3]).max())
                assert np.abs(rot - want[:3, :3]).max() < 1e-5
        assert worst <= 1e-6
    finally:
        p.disconnect(cid)


def test_f1_f2_mirror_symmetry():
    rng = np.random.default_rng(3)
    k = 50
    spread = rng.uniform(0, np.pi, k)
    prox = rng.uniform(0, D(140), (k, 3))
    prox[:, 1] = prox[:, 0]
    dist = prox / 3 + rng.uniform(0, 0.1, (k, 3))
    dist[:, 1] = dist[:, 0]
    pose = HAND.fk(joints_from_parts(HAND, spread, prox, np.minimum(dist, D(48))))
    m = np.array([-1.0, 1, 1])
    assert np.allclose(pose.pad_centres[:, 1], pose.pad_centres[:, 0] * m, atol=1e-12)
    assert np.allclose(pose.pad_normals[:, 1], pose.pad_normals[:, 0] * m, atol=1e-12)
    # F3 lies in the x = 0 plane.
    assert np.allclose(pose.pad_centres[:, 2, 0], 0, atol=1e-12)


def test_pad_normals_unit_and_out_of_the_face():
    pose = HAND.fk(np.zeros((1, 8)))
    assert np.allclose(np.linalg.norm(pose.pad_normals, axis=-1), 1)
    # Flat, open hand: pads face up (+z) and inwards; F3 faces -y, F1/F2 face +y.
    n = pose.pad_normals[0]
    assert (n[:, 2] > 0.7).all() and n[0, 1] > 0 and n[2, 1] < 0
    # The pad centre is on the distal link's surface: signed distance 0 to its link.
    sd = HAND.signed_distance(pose.pad_centres[0], pose.link_frames[0])
    for f, link in enumerate(HAND.pad_links):
        assert abs(sd[link, f]) < 1e-9


def test_coupling_and_breakaway_law():
    m = np.radians(np.linspace(0, 140, 15))
    prox, dist = finger_drive(m)
    assert np.allclose(prox, m) and np.allclose(dist, m / 3)
    mb = D(50)
    prox, dist = finger_drive(m, breakaway=mb)
    before = m <= mb
    assert np.allclose(prox[before], m[before]) and np.allclose(dist[before], m[before] / 3)
    assert np.allclose(prox[~before], mb)
    expect = np.minimum(4 / 3 * m[~before] - mb, D(48))
    assert np.allclose(dist[~before], expect)
    # Continuous at breakaway; absolute distal angle (prox + dist) follows 4/3 m until the limit.
    p_b, d_b = finger_drive(mb, breakaway=mb)
    assert d_b == pytest.approx(mb / 3)
    free = dist < D(48) - 1e-12
    assert np.allclose((prox + dist)[free], 4 / 3 * m[free])
    # Saturation at the limits.
    p_hi, d_hi = finger_drive(D(200))
    assert p_hi == pytest.approx(D(140)) and d_hi == pytest.approx(D(48))


def test_reachable_by_drive_and_limits():
    q = coupled_joints(HAND, D([30.0]), D([[20.0, 40.0, 60.0]]))
    assert reachable_by_drive(HAND, q).all() and not breakaway_state(HAND, q).any()
    broke = q.copy()
    broke[0, 2] += 0.2
    assert reachable_by_drive(HAND, broke).all() and breakaway_state(HAND, broke)[0, 0]
    below = q.copy()
    below[0, 5] -= 0.05  # F2 distal below its coupled value: the drive cannot do that
    assert not reachable_by_drive(HAND, below).any()
    unequal = q.copy()
    unequal[0, 3] += 0.1  # the two spread joints share one motor
    assert not reachable_by_drive(HAND, unequal).any()
    over = q.copy()
    over[0, 1] = D(141)
    assert not HAND.within_limits(over).any()
    assert HAND.within_limits(HAND.clip(over)).all()


def test_self_collision_examples():
    # Open hand: free. Spread 90 with F1 fully closed over the palm: the fingertip hits the palm.
    q_open = coupled_joints(HAND, D([0.0]), D([[0.0, 0.0, 0.0]]))
    q_palm = coupled_joints(HAND, D([90.0]), D([[140.0, 0.0, 0.0]]))
    # Spread 90, F1 and F2 closed to meet in the middle: their distal links overlap.
    q_meet = coupled_joints(HAND, D([90.0]), D([[120.0, 120.0, 0.0]]))
    frames = HAND.fk(np.concatenate([q_open, q_palm, q_meet])).link_frames
    assert HAND.self_collision(frames).tolist() == [False, True, True]


def _hand_data():
    return yaml.safe_load((HANDS_DIR / "barrett_bh8_282.yaml").read_text())


def test_bad_hand_files(tmp_path):
    with pytest.raises(InputError, match="unknown hand 'nope'"):
        load_hand("nope")
    with pytest.raises(InputError, match="does not exist"):
        load_hand(tmp_path / "missing.yaml")
    data = _hand_data()
    del data["pad"]["offset"]
    with pytest.raises(InputError, match="missing field pad.offset"):
        parse_hand(data, "bad.yaml")
    data = _hand_data()
    data["links"]["f1_proximal"]["collision"][0]["radius"] = -0.01
    with pytest.raises(InputError, match=r"radius = -0.01 must be > 0"):
        parse_hand(data, "bad.yaml")
    data = _hand_data()
    data["joints"][0]["lower_deg"] = 200
    with pytest.raises(InputError, match="lower_deg must be <= upper_deg"):
        parse_hand(data, "bad.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_hand(bad)
    data = _hand_data()
    data["joints"][2]["child"] = "f9_distal"
    with pytest.raises(InputError, match="f9_distal"):
        parse_hand(data, "bad.yaml")


def test_cli_urdf_and_fk(tmp_path, capsys):
    out = tmp_path / "h.urdf"
    assert main(["hand", "urdf", "barrett_bh8_282", "-o", str(out)]) == 0
    text = out.read_text()
    assert text.count("<joint ") == 8 and text.count("<mimic ") == 3
    assert main(["hand", "fk", "--proximal", "60", "60", "60", "--json"]) == 0
    assert "pad_centres_mm" in capsys.readouterr().out
    assert main(["hand", "urdf", "nope", "-o", str(out)]) == 2
    assert "unknown hand" in capsys.readouterr().err
