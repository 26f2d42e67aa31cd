"""Marking contacts on a rendered picture and composing panels (pure numpy).

Synthesized contacts are drawn as red rings, realized contacts as green discs, on top of the
rendered image (projected with the picture's own :class:`fgs.render.camera.Camera`), so pads
and the object cannot hide them.
"""

from __future__ import annotations

import numpy as np

from fgs.geometry.transforms import apply
from fgs.render.camera import Camera, frame_grasp

SYNTHESIZED_RGB = (220, 30, 30)
REALIZED_RGB = (20, 170, 40)


def mark(rgb: np.ndarray, camera: Camera, points: np.ndarray, colour: tuple[int, int, int], *,
         radius: float = 6.0, ring: float | None = None) -> np.ndarray:
    """A copy of ``rgb (H,W,3) uint8`` with a disc (or, with ``ring`` px, a ring of that width)
    of ``radius`` px at the pixel of every finite world point of ``points (n,3)`` m."""
    out = np.array(rgb, np.uint8, copy=True)
    pts = np.asarray(points, float).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(1)]
    if not len(pts):
        return out
    px, _ = camera.project(pts)
    rows, cols = np.mgrid[0:out.shape[0], 0:out.shape[1]]
    for c, r in px:
        d = np.hypot(cols + 0.5 - c, rows + 0.5 - r)
        sel = d <= radius if ring is None else (d <= radius) & (d >= radius - ring)
        out[sel] = colour
    return out


def hand_points(hand, palm2obj: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(n,3) m, object frame: the corners of every collision primitive of the posed hand (FK of
    the hand model), what a camera must keep in view."""
    from fgs.hand.urdf import shape_corners

    frames = np.asarray(palm2obj, float) @ hand.fk(np.asarray(joints, float)[None]).link_frames[0]
    return np.concatenate([apply(frames[i], shape_corners(s))
                           for i, link in enumerate(hand.links) for s in link.shapes])


def grasp_camera(hand, vertices: np.ndarray, palm2obj: np.ndarray, joints: np.ndarray,
                 width: int = 480, height: int = 360) -> Camera:
    """The camera of one grasp's picture: object and hand in view, seen from the palm's side."""
    pts = np.concatenate([np.asarray(vertices, float), hand_points(hand, palm2obj, joints)])
    return frame_grasp(pts, palm2obj, width=width, height=height)


def marked(rgb: np.ndarray, camera: Camera, targets: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """The picture with the synthesized (red rings) and realized (green discs) contacts."""
    out = mark(rgb, camera, targets, SYNTHESIZED_RGB, radius=8.0, ring=2.5)
    return mark(out, camera, contacts, REALIZED_RGB, radius=4.0)
