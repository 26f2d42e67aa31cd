"""``fgs render``: a picture is not blank and shows each hand link where forward kinematics of
the hand model puts it (projected with the picture's own camera)."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.geometry.transforms import apply, make_transform
from fgs.hand import load_hand
from fgs.hand.urdf import write_urdf
from fgs.realize import synthetic
from fgs.render.camera import look_at, perspective
from fgs.render.core import REALIZED_RGB, grasp_camera, marked
from fgs.render.scene import render_grasp


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    hand = load_hand("barrett_bh8_282")
    urdf = write_urdf(hand, tmp_path_factory.mktemp("render") / "hand.urdf")
    case = synthetic.box_case(hand)
    return hand, urdf, case


def _shape_centres(hand, palm2obj, joints):
    """(n,3) object-frame centres of every collision primitive (numpy FK) and their link rows."""
    frames = palm2obj @ hand.fk(joints[None]).link_frames[0]
    pts, rows = [], []
    for i, link in enumerate(hand.links):
        for s in link.shapes:
            pts.append((frames[i] @ s.shape2link)[:3, 3])
            rows.append(i)
    return np.array(pts), np.array(rows)


def _own_link_share(hand, urdf, case, palm_rendered):
    cam = grasp_camera(hand, case.vertices, case.palm2obj, case.joints)
    pic = render_grasp(urdf, hand.joint_names, case.vertices, case.faces, palm_rendered,
                       case.joints, cam)
    pts, rows = _shape_centres(hand, case.palm2obj, case.joints)
    px, depth = cam.project(pts)
    c, r = np.floor(px).astype(int).T
    inside = (c >= 0) & (c < cam.width) & (r >= 0) & (r < cam.height)
    assert inside.all()
    own = pic.link[r, c] == rows
    hidden = (pic.body[r, c] != 0) & (pic.depth[r, c] < depth)
    return pic, cam, own, hidden


def test_render_shows_the_hand_where_fk_puts_it(scene):
    hand, urdf, case = scene
    pic, cam, own, hidden = _own_link_share(hand, urdf, case, case.palm2obj)
    # not blank: background, object and hand all present, in more than a handful of pixels
    counts = np.bincount(pic.body.ravel(), minlength=3)
    assert (counts[:3] > 0.02 * pic.body.size).all(), counts
    assert len(np.unique(pic.rgb.reshape(-1, 3), axis=0)) > 20
    # every primitive's centre shows its own link, or something nearer hides it
    assert (own | hidden).all()
    assert own.mean() >= 0.5
    # the contacts are marked where the camera projects them
    out = marked(pic.rgb, cam, case.hypothesis.contacts, case.hypothesis.contacts)
    px, _ = cam.project(case.hypothesis.contacts)
    for c, r in np.floor(px).astype(int):
        assert tuple(out[r, c]) == REALIZED_RGB


def test_the_fk_check_fails_for_a_misplaced_hand(scene):
    hand, urdf, case = scene
    moved = case.palm2obj @ make_transform(np.eye(3), np.array([0.04, 0.0, 0.0]))
    _, _, own, hidden = _own_link_share(hand, urdf, case, moved)
    assert not (own | hidden).all() or own.mean() < 0.5


def test_camera_projection_matches_opengl_conventions():
    view = look_at(np.array([0.0, 0, 1]), np.zeros(3), np.array([0.0, 1, 0]))
    proj = perspective(90.0, 1.0, 0.1, 10.0)
    from fgs.render.camera import Camera

    cam = Camera(view, proj, 100, 100)
    px, d = cam.project(np.array([[0.0, 0, 0], [0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]]))
    np.testing.assert_allclose(px[0], [50, 50])
    assert px[1, 0] > 50 and px[2, 1] < 50  # +x to the right, +y up (row 0 at the top)
    assert d[3] < d[0]  # nearer points have smaller depth-buffer values
    np.testing.assert_allclose(apply(view, np.zeros((1, 3))), [[0, 0, -1]])


def test_cli_writes_one_png_per_stable_grasp(realized_box, tmp_path):
    import matplotlib.pyplot as plt

    from fgs.cli import main

    path, *_ = realized_box
    assert main(["render", str(path), "-o", str(tmp_path / "pics"),
                 "--panel", str(tmp_path / "panel.png")]) == 0
    pngs = sorted((tmp_path / "pics").glob("*.png"))
    assert [p.name for p in pngs] == ["run000.png"]  # run 1 has no grasp
    img = plt.imread(pngs[0])
    assert img.shape[:2] == (360, 480) and img.std() > 0.05
    assert (tmp_path / "panel.png").is_file()
    assert main(["render", str(path), "-o", str(tmp_path / "x"), "--mesh",
                 str(tmp_path / "gone.stl")]) == 2
