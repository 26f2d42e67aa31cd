"""Rerun logging of a posed hand: every link's collision primitives (boxes and cylinders).

Used by ``fgs reach`` and meant for reuse by plan and realize::

    pose = hand.fk(joints[None])
    log_hand(rec, "world/hand", hand, pose.link_frames[0])            # palm frame
    log_hand(rec, "world/hand", hand, pose.link_frames[0], palm2world)  # in another frame
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fgs.geometry.transforms import matrix_to_quat
from fgs.hand.model import HandModel

#: RGBA per link role.
COLOURS = {"palm": (70, 70, 80, 255), "knuckle": (140, 140, 150, 255),
           "proximal": (180, 180, 190, 255), "distal": (220, 150, 70, 255)}


def _colour(name: str) -> tuple[int, int, int, int]:
    for key, rgba in COLOURS.items():
        if key in name:
            return rgba
    return (150, 150, 150, 255)


def _xyzw(rot: np.ndarray) -> np.ndarray:
    q = matrix_to_quat(rot).reshape(-1, 4)  # wxyz
    return q[:, [1, 2, 3, 0]]


def log_hand(rec: Any, entity_path: str, hand: HandModel, link_frames: np.ndarray,
             palm2world: np.ndarray | None = None, pads: bool = True) -> None:
    """Log ``hand`` posed at ``link_frames (n_links, 4, 4)`` link2palm under ``entity_path``.

    ``palm2world (4, 4)`` places the palm (default: identity). Each link becomes
    ``<entity_path>/<link>`` with its boxes and cylinders; ``pads`` adds the pad centres and
    normals (arrows, 2 cm) under ``<entity_path>/pads``.
    """
    import rerun as rr

    frames = np.asarray(link_frames, dtype=float)
    if palm2world is not None:
        frames = np.asarray(palm2world, dtype=float) @ frames
    for li, link in enumerate(hand.links):
        colour = _colour(link.name)
        shapes = [(s, frames[li] @ s.shape2link) for s in link.shapes]
        boxes = [(s, t) for s, t in shapes if s.type == "box"]
        cyls = [(s, t) for s, t in shapes if s.type == "cylinder"]
        spheres = [(s, t) for s, t in shapes if s.type == "sphere"]
        base = f"{entity_path}/{link.name}"
        if boxes:
            rec.log(f"{base}/boxes", rr.Boxes3D(
                sizes=[s.size for s, _ in boxes], centers=[t[:3, 3] for _, t in boxes],
                quaternions=_xyzw(np.stack([t[:3, :3] for _, t in boxes])),
                colors=[colour] * len(boxes), fill_mode="solid"))
        if cyls:
            rec.log(f"{base}/cylinders", rr.Cylinders3D(
                lengths=[s.length for s, _ in cyls], radii=[s.radius for s, _ in cyls],
                centers=[t[:3, 3] for _, t in cyls],
                quaternions=_xyzw(np.stack([t[:3, :3] for _, t in cyls])),
                colors=[colour] * len(cyls), fill_mode="solid"))
        if spheres:
            rec.log(f"{base}/spheres", rr.Points3D(
                [t[:3, 3] for _, t in spheres], radii=[s.radius for s, _ in spheres],
                colors=[colour] * len(spheres)))
    if pads:
        from fgs.hand.kinematics import pads_from_frames

        c, n = pads_from_frames(hand, frames[None])
        rec.log(f"{entity_path}/pads", rr.Arrows3D(
            origins=c[0], vectors=0.02 * n[0], colors=[(220, 40, 40, 255)] * 3))
