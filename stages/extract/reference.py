"""The scalar reference of :func:`fgs.extract.core.evaluate_candidates`: one candidate, its
neighbourhood found by a loop over the cloud and each criterion of Eq. 2 written out, in the
order :mod:`fgs.extract.core` documents. The tests cross-check the vectorised kernel against it
on generated shapes; it is not used by the pipeline.
"""

from __future__ import annotations

import math

import numpy as np

from fgs.extract.config import ExtractConfig
from fgs.extract.core import ACCEPTED, NORMAL, PLANARITY, SPARSE, SUPPORT
from fgs.extract.support import strip_reference


def evaluate_candidate_reference(
    points: np.ndarray, normals: np.ndarray, i: int, radius: float, cfg: ExtractConfig,
    border: np.ndarray | None = None,
) -> tuple[int, np.ndarray]:
    """Scalar reference of :func:`evaluate_candidates` for candidate point ``i``: (reason, n̄)."""
    p_i, n_i = points[i], normals[i]
    nb = [j for j in range(len(points))
          if np.linalg.norm(points[j] - p_i) <= radius and normals[j] @ n_i > cfg.facing_min_cos]
    mean = np.sum([normals[j] for j in nb], axis=0) if nb else n_i
    n_bar = mean / np.linalg.norm(mean) if np.linalg.norm(mean) > 1e-12 else n_i
    reason = _disc_reference(points, normals, nb, p_i, n_bar, radius, cfg, border)
    if reason != ACCEPTED and cfg.strip and strip_reference(points, normals, nb, p_i, n_bar,
                                                            radius, cfg):
        return ACCEPTED, n_bar
    return reason, n_bar


def _disc_reference(points, normals, nb, p_i, n_bar, radius, cfg, border) -> int:
    if len(nb) < cfg.min_points_per_disc:
        return SPARSE
    d = np.array([(points[j] - p_i) @ n_bar for j in nb])
    if d.std() / radius > cfg.planarity_max:
        return PLANARITY
    ang = np.array([math.acos(min(1.0, max(-1.0, normals[j] @ n_bar))) for j in nb])
    if math.degrees(math.sqrt(np.mean(ang**2))) > cfg.normal_spread_max_deg:
        return NORMAL
    if not cfg.support:
        return ACCEPTED
    flat = {j: (points[j] - p_i) - ((points[j] - p_i) @ n_bar) * n_bar for j in nb}
    centroid = np.mean(list(flat.values()), axis=0)
    e1 = np.cross(n_bar, [1.0, 0, 0] if abs(n_bar[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n_bar, e1)
    az = sorted(math.atan2(f @ e2, f @ e1) for f in flat.values()
                if np.linalg.norm(f) >= cfg.support_ring_inner * radius)
    gaps = [(b - a, a) for a, b in zip(az, az[1:], strict=False)]
    gaps.append((az[0] + 2 * math.pi - az[-1], az[-1]) if az else (2 * math.pi, -0.5 * math.pi))
    gap, start = max(gaps)
    if (np.linalg.norm(centroid) / radius <= cfg.support_centroid_max
            and math.degrees(gap) <= 360.0 / cfg.support_sectors):
        return ACCEPTED
    if border is not None:
        mid = start + 0.5 * gap
        for j in nb:
            if not border[j]:
                continue
            a = math.atan2(flat[j] @ e2, flat[j] @ e1)
            diff = abs((a - mid + math.pi) % (2 * math.pi) - math.pi)
            if diff <= 0.5 * gap + math.radians(30.0) or flat[j] @ centroid <= 0:
                return ACCEPTED
    return SUPPORT


__all__ = ["evaluate_candidate_reference"]
