"""Rerun view of ``fgs hierarchy`` (paper Fig. 2–3): each level's cells in distinct colours.

Entities (object frame, m), logged on the ``level`` timeline at sequence k for each level k
(scrub the timeline to walk down the hierarchy; the viewer opens on the top level, the paper's
Fig. 3 with 20 cells):

* ``hierarchy/members``                 — every unit coloured by its level-k cell;
* ``hierarchy/representatives``         — the cells' representative units (k ≥ 1; the units
  themselves on level 0), larger points in the cell's colour;
* ``hierarchy/representative_normals``  — their normals, arrows 2 r long;
* ``hierarchy/cloud``                      — the cloud, grey (context);
* ``hierarchy/top_edges``                  — lines from each top cell's representative to the
  representatives of its children (the parent–child edges of Fig. 2).
"""

from __future__ import annotations

import colorsys

import numpy as np

from fgs.hierarchy.core import Hierarchy


def cell_colours(m: int) -> np.ndarray:
    """(m, 3) uint8 distinct colours: golden-ratio hues, alternating lightness."""
    hue = (np.arange(m) * 0.618033988749895) % 1.0
    light = np.where(np.arange(m) % 2 == 0, 0.5, 0.65)
    rgb = [colorsys.hls_to_rgb(h, v, 0.85) for h, v in zip(hue, light, strict=True)]
    return (np.asarray(rgb).reshape(m, 3) * 255).astype(np.uint8)


def log_hierarchy(rec, hierarchy: Hierarchy, cloud_points: np.ndarray | None = None,
                  radius: float = 0.01) -> None:
    """Log ``hierarchy`` to the rerun ``RecordingStream`` ``rec`` (static entities)."""
    import rerun as rr

    rec.log("hierarchy", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if cloud_points is not None:
        rec.log("hierarchy/cloud", rr.Points3D(cloud_points, colors=(170, 170, 170),
                                               radii=radius * 0.04), static=True)
    units = hierarchy.levels[0].positions
    for k, level in enumerate(hierarchy.levels):
        rec.set_time("level", sequence=k)
        colours = cell_colours(level.size)
        cell_of_unit = np.empty(len(units), np.int64)
        cell_of_unit[level.members] = np.repeat(np.arange(level.size),
                                                np.diff(level.members_indptr))
        rec.log("hierarchy/members",
                rr.Points3D(units, colors=colours[cell_of_unit], radii=radius * 0.15,
                            class_ids=cell_of_unit))
        rec.log("hierarchy/representatives",
                rr.Points3D(level.positions, colors=colours, radii=radius * 0.35))
        rec.log("hierarchy/representative_normals",
                rr.Arrows3D(origins=level.positions, vectors=level.normals * 2 * radius,
                            colors=colours))
    if len(hierarchy.levels) > 1:
        top, below = hierarchy.levels[-1], hierarchy.levels[-2]
        strips = [np.stack([top.positions[i], below.positions[c]])
                  for i in range(top.size) for c in top.children_of(i)]
        rec.log("hierarchy/top_edges", rr.LineStrips3D(strips, radii=radius * 0.02,
                                                       colors=(90, 90, 90)), static=True)
