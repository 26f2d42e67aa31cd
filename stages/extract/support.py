"""Is the disc resting on the surface? The three support rules of :mod:`fgs.extract.core`.

All functions work on the flat (candidate q, neighbour j) pairs of the facing neighbourhoods N_q
(arrays of length P, grouped by q) with, per pair, the neighbour's offset projected on the disc
plane ``flat (P, 3)`` (m) and its signed height above it ``height (P,)`` (m, along the unit
normal n̄_q). Everything is vectorised over the pairs; the per-candidate outputs are ``(m,)``.

* **Disc support** (:func:`max_gaps`): the outer ring must hold points in every direction.
* **Strip support** (:func:`strip_support`): on a part narrower than the disc (a spoon handle,
  a thin rod) the pad overhangs both sides. It still rests on the surface when the points
  within a thin band below the disc plane form a strip through the candidate that runs the
  full length of the disc, is centred on it and has a minimum width, and the facing surface
  itself ends on both sides of the strip (the part really is narrow, not a wide surface that
  curves away, which keeps wide objects exactly as before). With ``strip_ridge: always`` (or
  as its fallback) the same strip is also accepted on a **convex ridge**: the surface goes on past
  ``strip_narrow`` · r on both sides of the strip (where the narrow rule needs it to end on
  both), falls below the band on both sides and nowhere rises above it (a screwdriver's round
  handle): the pad touches along the ridge line. A face beside a rounded edge, whose surface
  ends on one side, is not a ridge. The strip must then be as wide as a ridge of
  curvature radius ``strip_ridge_min_radius`` · r gives it (a parabola of radius R crosses a
  band of depth h at ±√(2Rh)), so the rounded edge of a box, a ridge of a few mm, stays out.
* **Scan borders** (:func:`border_on_gap_side`): on a partial scan the surface goes on beyond
  the observed region. When scan-border points lie on the side where the disc lacks support,
  the missing support is unseen surface, not the object's edge, and is not held against it.
"""

from __future__ import annotations

import math

import numpy as np

from fgs.geometry.neighbours import segment_sum

#: support modes of an accepted candidate (``FingertipSpace.support_mode``)
SUPPORT_MODES = ("disc", "strip", "scan-border")
DISC, STRIP, SCAN_BORDER = range(len(SUPPORT_MODES))


def max_gaps(query: np.ndarray, azimuth: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Largest gap (rad) between consecutive azimuths of each query, wrapping at 2π, and the
    azimuth (rad) of the gap's middle. An empty ring has gap 2π and middle 0."""
    gap_out = np.full(m, 2 * math.pi)
    mid_out = np.zeros(m)
    if len(query) == 0:
        return gap_out, mid_out
    order = np.lexsort((azimuth, query))
    q, a = query[order], azimuth[order]
    starts = np.flatnonzero(np.r_[True, q[1:] != q[:-1]])
    ends = np.r_[starts[1:], len(q)] - 1
    gap = np.diff(a, append=0.0)
    gap[ends] = a[starts] + 2 * math.pi - a[ends]  # wrap-around gap closes each circle
    # The largest gap of each group: the last entry when sorted by (query, gap).
    best = np.lexsort((gap, q))
    last = best[np.r_[starts[1:], len(q)] - 1]
    gap_out[q[starts]] = gap[last]
    mid_out[q[starts]] = a[last] + 0.5 * gap[last]
    return gap_out, mid_out


def _segment_extremes(values: np.ndarray, query: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-query max and min of ``values (P,)`` (0 for a query without pairs)."""
    hi = np.full(m, -np.inf)
    lo = np.full(m, np.inf)
    np.maximum.at(hi, query, values)
    np.minimum.at(lo, query, values)
    return np.where(np.isfinite(hi), hi, 0.0), np.where(np.isfinite(lo), lo, 0.0)


def strip_axes(flat: np.ndarray, query: np.ndarray, m: int, unit_n: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(t, b) (m, 3): the long axis of each neighbourhood's projection and b = n̄ × t."""
    count = np.maximum(np.bincount(query, minlength=m), 1)[:, None, None]
    outer = segment_sum((flat[:, :, None] * flat[:, None, :]).reshape(-1, 9), query, m)
    mean = segment_sum(flat, query, m) / count[:, :, 0]
    cov = outer.reshape(m, 3, 3) / count - mean[:, :, None] * mean[:, None, :]
    _, vec = np.linalg.eigh(cov)
    t = vec[:, :, 2]
    b = np.cross(unit_n, t)
    norm = np.linalg.norm(b, axis=1, keepdims=True)
    return t, b / np.where(norm > 0, norm, 1.0)


def strip_support(flat: np.ndarray, height: np.ndarray, query: np.ndarray, m: int,
                  unit_n: np.ndarray, radius: float, cfg) -> dict[str, np.ndarray]:
    """Strip support of every candidate: ``ok (m,) bool`` and the strip's statistics.

    cfg : :class:`ExtractConfig`. The carrying set S_q is the part of N_q no lower than
    ``strip_band``·r below the disc plane; its planarity is judged with the disc's threshold.
    Normal spread is not: across a rod the normals turn by design (the pad touches along a
    line), and the band already bounds how far the surface falls away under the pad.
    """
    t, b = strip_axes(flat, query, m, unit_n)
    across = np.einsum("ij,ij->i", flat, b[query])
    hi_n, lo_n = _segment_extremes(across, query, m)
    narrow = np.maximum(hi_n, -lo_n) <= cfg.strip_narrow * radius

    rest = height >= -cfg.strip_band * radius
    ridge = np.zeros(m, bool)
    if cfg.strip_ridge == "always":
        # Nothing above the band (the pad would rest on it instead), and the surface falls
        # below the band on both sides of the strip.
        top, _ = _segment_extremes(np.where(rest, height, -np.inf), query, m)
        fallen = ~rest
        hi_f, lo_f = _segment_extremes(np.where(fallen, across, 0.0), query, m)
        wide = np.minimum(hi_n, -lo_n) >= cfg.strip_narrow * radius
        ridge = wide & (top <= cfg.strip_band * radius) & (hi_f > 0) & (lo_f < 0)
    qs = query[rest]
    count = np.bincount(qs, minlength=m)
    safe = np.maximum(count, 1)
    h = height[rest]
    mean_h = segment_sum(h, qs, m) / safe
    planarity = np.sqrt(np.maximum(segment_sum(h**2, qs, m) / safe - mean_h**2, 0.0)) / radius
    offset = np.linalg.norm(segment_sum(flat[rest], qs, m) / safe[:, None], axis=1) / radius
    along = np.einsum("ij,ij->i", flat[rest], t[qs])
    hi_a, lo_a = _segment_extremes(along, qs, m)
    hi_w, lo_w = _segment_extremes(across[rest], qs, m)
    reach = cfg.support_ring_inner * radius
    # As dense as a disc must be: min_points_per_disc over the disc's area, here a 2r-long strip.
    dense = count >= cfg.min_points_per_disc * (2 * radius * (hi_w - lo_w)) / (math.pi * radius**2)
    halfwidth = np.minimum(hi_w, -lo_w)
    ridge &= halfwidth >= ridge_halfwidth(radius, cfg)
    ok = ((narrow | ridge) & dense & (count >= cfg.strip_min_points)
          & (planarity <= cfg.planarity_max)
          & (offset <= cfg.support_centroid_max)
          & (hi_a >= reach) & (-lo_a >= reach)
          & (halfwidth >= cfg.strip_min_halfwidth * radius))
    return {"ok": ok, "width": (hi_w - lo_w), "narrow": narrow, "ridge": ridge & ok}


def ridge_halfwidth(radius: float, cfg) -> float:
    """m: the least half-width of a ridge's carrying strip, √(2 R h) for a ridge of curvature
    radius R = ``strip_ridge_min_radius`` · r under a band of depth h = ``strip_band`` · r."""
    return math.sqrt(2.0 * cfg.strip_ridge_min_radius * cfg.strip_band) * radius


def border_on_gap_side(flat: np.ndarray, query: np.ndarray, border_j: np.ndarray, m: int,
                       gap_mid: np.ndarray, gap: np.ndarray, e1: np.ndarray, e2: np.ndarray,
                       offset_vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(on_gap_side (m,) bool, touches (m,) bool) for scan-border neighbours.

    ``touches``: N_q holds a scan-border point. ``on_gap_side``: one of them lies towards the
    unsupported side — within half the largest ring gap (plus 30°) of the gap's middle, or, for
    a covered ring, in the half-plane opposite the projected centroid ``offset_vec (m, 3)``.
    """
    sel = border_j
    touches = np.bincount(query[sel], minlength=m) > 0
    qb, fb = query[sel], flat[sel]
    az = np.arctan2(np.einsum("ij,ij->i", fb, e2[qb]), np.einsum("ij,ij->i", fb, e1[qb]))
    diff = np.abs((az - gap_mid[qb] + math.pi) % (2 * math.pi) - math.pi)
    in_gap = diff <= 0.5 * gap[qb] + math.radians(30.0)
    opposite = np.einsum("ij,ij->i", fb, offset_vec[qb]) <= 0
    side = np.bincount(qb[in_gap | opposite], minlength=m) > 0
    return side & touches, touches


def strip_reference(points: np.ndarray, normals: np.ndarray, nb: list[int], p_i: np.ndarray,
                    n_bar: np.ndarray, radius: float, cfg) -> bool:
    """Scalar reference of :func:`strip_support` for one candidate (its neighbour list ``nb``)."""
    if not nb:
        return False
    flat = np.array([(points[j] - p_i) - ((points[j] - p_i) @ n_bar) * n_bar for j in nb])
    height = np.array([(points[j] - p_i) @ n_bar for j in nb])
    _, vec = np.linalg.eigh(np.cov(flat.T, bias=True))
    t = vec[:, 2]
    b = np.cross(n_bar, t)
    b /= np.linalg.norm(b)
    across = flat @ b
    narrow = max(across.max(), -across.min()) <= cfg.strip_narrow * radius
    rest = height >= -cfg.strip_band * radius
    if not rest.any():
        return False
    h, f, c = height[rest], flat[rest], across[rest]
    if not narrow:
        fallen = across[~rest]
        wide = min(across.max(), -across.min()) >= cfg.strip_narrow * radius
        if not (cfg.strip_ridge == "always" and wide and h.max() <= cfg.strip_band * radius
                and fallen.size and fallen.max() > 0 and fallen.min() < 0
                and min(c.max(), -c.min()) >= ridge_halfwidth(radius, cfg)):
            return False
    along = f @ t
    reach = cfg.support_ring_inner * radius
    width = c.max() - c.min()
    return bool(rest.sum() >= cfg.strip_min_points
                and rest.sum() >= cfg.min_points_per_disc * 2 * radius * width / (math.pi * radius**2)
                and h.std() / radius <= cfg.planarity_max
                and np.linalg.norm(f.mean(0)) / radius <= cfg.support_centroid_max
                and along.max() >= reach and -along.min() >= reach
                and min(c.max(), -c.min()) >= cfg.strip_min_halfwidth * radius)
