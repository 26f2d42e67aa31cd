"""Scan borders: where a partial scan's surface goes on unseen (for the support criterion).

A single view ends in two kinds of place. At a **true border** the object ends (a plate's rim,
a box edge): a fingertip disc there overhangs, and support rightly rejects it. At a **scan
border** the surface goes on where the camera cannot see it:

* a **grazing** point — its normal is more than ``border_grazing_deg`` off the ray to its
  camera: a smooth surface turning away, soon beyond the sensor's last return (the virtual
  sensor returns nothing past 80°); box faces seen from an oblique camera stay below 70°;
* a **shadowed** point — an image neighbour within 2 px is nearer by more than
  ``border_depth_jump``: the surface goes on behind a nearer one (a depth discontinuity).

The sensor knows the view; this module only applies the rule. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from fgs.extract.config import ExtractConfig


def grazing(points: np.ndarray, normals: np.ndarray, eyes: np.ndarray, max_deg: float) -> np.ndarray:
    """(n,) bool: the angle between each normal and the ray to its camera exceeds ``max_deg``.

    points, normals : (n, 3) m / unit outward; eyes : (3,) or (n, 3) m, camera centres.
    """
    ray = np.asarray(eyes, float) - points
    ray /= np.maximum(np.linalg.norm(ray, axis=-1, keepdims=True), 1e-12)
    return np.einsum("ij,ij->i", normals, np.broadcast_to(ray, points.shape)) < np.cos(
        np.radians(max_deg))


def scan_border(points: np.ndarray, normals: np.ndarray, eyes: np.ndarray,
                depth_jump: np.ndarray | None, cfg: ExtractConfig) -> np.ndarray:
    """(n,) bool scan-border points: grazing, or shadowed (``depth_jump (n,)`` m, None = unknown)."""
    out = grazing(points, normals, eyes, cfg.border_grazing_deg)
    if depth_jump is not None:
        out |= np.asarray(depth_jump, float) > cfg.border_depth_jump
    return out
