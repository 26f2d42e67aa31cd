"""Which contacts a fingertip can get to: free room in front of the contact (our extension).

A fingertip unit is a disc the pad can rest on (docs/CONVENTIONS.md §2), but the pad belongs
to a finger: the distal link stands out of the surface by its own thickness, so a disc at the
bottom of a crevice — the plane's wing root beside the fuselage, under a handle — is a unit no
finger can reach. The search cannot tell (its objective knows Q and R only), and every round
that picks such a unit is lost to the final check's collision or fit test (measured on the
plane r1: rounds with such a unit never passed; docs/fit.md, "Access").

The test: a unit (p, n) is **blocked** when more than ``max_points`` cloud points lie in the
column in front of its disc — axial distance (x − p)·n in (``height_min``, ``height_max``)
and radial distance from the axis below ``radius``. ``height_min`` keeps the disc's own
surface, its curvature and noise out of the column (a concave patch of radius 37 mm rises
1.8 mm at the pad's edge); ``height_max`` is the room a distal link needs.

Nodes above level 0 stand for their member units: a node is blocked when more than half of
the units below it are.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fgs.geometry.neighbours import radius_neighbourhoods


def blocked_units(points: np.ndarray, unit_positions: np.ndarray, unit_normals: np.ndarray,
                  radius: float, height_min: float, height_max: float, max_points: int = 0,
                  tree: cKDTree | None = None) -> np.ndarray:
    """(u,) bool: units whose column in front of the disc holds more than ``max_points``
    cloud points.

    points : (n, 3) float64, m, object frame ; unit_positions (u, 3) m ; unit_normals (u, 3)
    unit, outward ; radius, height_min, height_max : m (the column's radius and axial range)
    """
    u = np.asarray(unit_positions, float).reshape(-1, 3)
    nrm = np.asarray(unit_normals, float).reshape(-1, 3)
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(u) == 0 or len(pts) == 0 or height_max <= height_min:
        return np.zeros(len(u), bool)
    mid = 0.5 * (height_min + height_max)
    # one ball per column, centred on its axis, enclosing the whole cylinder
    ball = float(np.hypot(0.5 * (height_max - height_min), radius))
    nb = radius_neighbourhoods(u + mid * nrm, pts, ball, tree)
    rel = pts[nb.index] - u[nb.query]
    axial = np.einsum("ij,ij->i", rel, nrm[nb.query])
    radial2 = np.einsum("ij,ij->i", rel, rel) - axial ** 2
    inside = (axial > height_min) & (axial < height_max) & (radial2 < radius ** 2)
    return np.bincount(nb.query[inside], minlength=len(u)) > max_points


def blocked_reference(points: np.ndarray, p: np.ndarray, n: np.ndarray, radius: float,
                      height_min: float, height_max: float, max_points: int = 0) -> bool:
    """Scalar reference of :func:`blocked_units` for one unit ``p, n (3,)``."""
    count = 0
    for x in np.asarray(points, float):
        axial = float((x - p) @ n)
        radial = float(np.linalg.norm((x - p) - axial * n))
        if height_min < axial < height_max and radial < radius:
            count += 1
    return count > max_points


def blocked_levels(hierarchy, unit_blocked: np.ndarray) -> list[np.ndarray]:
    """Per hierarchy level, (m_l,) bool: level 0 is ``unit_blocked``; a node above is blocked
    when more than half of the units below it are."""
    share = [np.asarray(unit_blocked, float)]
    count = [np.ones(len(unit_blocked))]
    for lv in hierarchy.levels[1:]:
        indptr = np.asarray(lv.children_indptr, np.int64)
        children = np.asarray(lv.children, np.int64)
        owner = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        m = len(indptr) - 1
        c = np.bincount(owner, count[-1][children], minlength=m)
        s = np.bincount(owner, share[-1][children] * count[-1][children], minlength=m)
        share.append(s / np.maximum(c, 1))
        count.append(c)
    return [sh > 0.5 for sh in share]


__all__ = ["blocked_units", "blocked_reference", "blocked_levels"]
