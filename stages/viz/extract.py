"""Rerun view of ``fgs extract`` (paper Fig. 3): cloud, units in blue, rejections in red.

Entities (object frame, m):

* ``object/cloud``                — the cloud, grey;
* ``object/units/points``         — unit positions, blue; ``object/units/normals`` arrows r long;
* ``object/units/discs``          — each unit's disc outline (radius r, ⊥ its normal);
* ``object/rejected/<criterion>`` — rejected candidates, red shades, one entity per criterion
  (``sparse``, ``planarity``, ``normal``, ``support``) so each can be toggled.
"""

from __future__ import annotations

import numpy as np

from fgs.extract.core import REASONS, FingertipSpace

BLUE = (40, 90, 230)
GREY = (170, 170, 170)
RESERVE = (40, 190, 210)  # units held in reserve: cyan beside the units' blue
REDS = {"sparse": (120, 0, 0), "planarity": (230, 30, 30), "normal": (250, 120, 60),
        "support": (255, 60, 170)}


def disc_outlines(centres: np.ndarray, normals: np.ndarray, radius: float,
                  segments: int = 16) -> np.ndarray:
    """Closed circles (u, segments+1, 3) of ``radius`` around ``centres`` ⊥ ``normals``."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(normals, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(normals, e1)
    t = np.linspace(0, 2 * np.pi, segments + 1)
    return (centres[:, None, :] + radius * (np.cos(t)[None, :, None] * e1[:, None, :]
                                            + np.sin(t)[None, :, None] * e2[:, None, :]))


def log_fingertip_space(rec, space: FingertipSpace, prefix: str = "object") -> None:
    """Log ``space`` to the rerun ``RecordingStream`` ``rec`` (static entities)."""
    import rerun as rr

    r = space.radius
    rec.log(f"{prefix}", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(f"{prefix}/cloud", rr.Points3D(space.points, colors=GREY, radii=r * 0.04),
            static=True)
    if space.n_units:
        rec.log(f"{prefix}/units/points",
                rr.Points3D(space.unit_positions, colors=BLUE, radii=r * 0.12), static=True)
        rec.log(f"{prefix}/units/normals",
                rr.Arrows3D(origins=space.unit_positions, vectors=space.unit_normals * r,
                            colors=BLUE), static=True)
        rec.log(f"{prefix}/units/discs",
                rr.LineStrips3D(list(disc_outlines(space.unit_positions, space.unit_normals, r)),
                                colors=BLUE, radii=r * 0.01), static=True)
    if len(space.reserve_positions):  # the convex ridges held for the planner (fgs.plan.reserve)
        rec.log(f"{prefix}/reserve/points",
                rr.Points3D(space.reserve_positions, colors=RESERVE, radii=r * 0.12), static=True)
        rec.log(f"{prefix}/reserve/discs",
                rr.LineStrips3D(list(disc_outlines(space.reserve_positions,
                                                   space.reserve_normals, r)),
                                colors=RESERVE, radii=r * 0.01), static=True)
    cand_pts = space.points[space.candidates]
    for code, name in enumerate(REASONS):
        if code == 0:
            continue
        sel = space.reason == code
        if sel.any():
            rec.log(f"{prefix}/rejected/{name}",
                    rr.Points3D(cand_pts[sel], colors=REDS[name], radii=r * 0.12), static=True)
