"""Hand collision geometry in numpy: signed distances of points, and link-link self-collision.

Two descriptions per link (both from the hand file):

- ``collision`` primitives (boxes, cylinders, spheres) — the same shapes the URDF carries;
  :func:`signed_distance` evaluates them exactly (negative inside), e.g. for checking the hand
  against an object's point cloud without a mesh;
- ``capsules`` — a coarse, slightly conservative envelope of each finger link, used by
  :func:`self_collision` to reject sampled postures whose links overlap. Finger–finger pairs use
  exact capsule–capsule distances; finger links against the palm use the palm's primitives at
  points along the capsule axes (the palm is a box and cylinders, not capsule-like).

Parent–child links always touch at their joint and are never tested against each other.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from fgs.hand.model import HandModel, Shape

#: Points per capsule axis used against the palm's primitives.
PALM_AXIS_SAMPLES = 6


# --- primitive signed distances (points already in the shape frame) ----------------------------
def sd_box(p: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Signed distance (...,) of points ``p (..., 3)`` to a centred box of full ``size (3,)``."""
    q = np.abs(p) - np.asarray(size) / 2
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0.0)


def sd_cylinder(p: np.ndarray, radius: float, length: float) -> np.ndarray:
    """Signed distance of ``p (..., 3)`` to a centred cylinder along z."""
    d = np.stack([np.hypot(p[..., 0], p[..., 1]) - radius, np.abs(p[..., 2]) - length / 2], -1)
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)


def sd_sphere(p: np.ndarray, radius: float) -> np.ndarray:
    return np.linalg.norm(p, axis=-1) - radius


def sd_shape(shape: Shape, p_shape: np.ndarray) -> np.ndarray:
    if shape.type == "box":
        return sd_box(p_shape, np.asarray(shape.size))
    if shape.type == "cylinder":
        return sd_cylinder(p_shape, shape.radius, shape.length)
    return sd_sphere(p_shape, shape.radius)


def _to_shape(shape2palm: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Palm-frame points (..., n, 3) into the shape frame given shape2palm (..., 4, 4)."""
    r = shape2palm[..., :3, :3]
    return (points - shape2palm[..., None, :3, 3]) @ r


def link_distance(hand: HandModel, link: int, points: np.ndarray,
                  link2palm: np.ndarray) -> np.ndarray:
    """Signed distance (..., n) of palm points ``(..., n, 3)`` to one link posed at
    ``link2palm (..., 4, 4)``; ``+inf`` for a link without shapes."""
    out = np.full(np.broadcast_shapes(points.shape[:-1], link2palm.shape[:-2] + (1,)), np.inf)
    for shape in hand.links[link].shapes:
        d = sd_shape(shape, _to_shape(link2palm @ shape.shape2link, points))
        out = np.minimum(out, d)
    return out


def signed_distance(hand: HandModel, points_palm: np.ndarray, link_frames: np.ndarray) -> np.ndarray:
    """``(n_links, n)`` signed distance, m, of ``points_palm (n, 3)`` to every link's collision
    shapes, for one posture ``link_frames (n_links, 4, 4)`` link2palm. Negative inside."""
    pts = np.asarray(points_palm, dtype=float).reshape(-1, 3)
    frames = np.asarray(link_frames, dtype=float)
    if frames.shape != (hand.n_links, 4, 4):
        raise ValueError(f"link_frames must be ({hand.n_links}, 4, 4), got {frames.shape}")
    return np.stack([link_distance(hand, i, pts, frames[i]) for i in range(hand.n_links)])


# --- capsules ---------------------------------------------------------------------------------
def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance (...,) between segments p1–q1 and p2–q2 (each (..., 3)); closest points after
    Ericson, Real-Time Collision Detection §5.1.9, vectorised (branches become ``where``)."""
    eps = 1e-12
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    denom = a * e - b * b
    a_s, e_s = np.maximum(a, eps), np.maximum(e, eps)
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.maximum(denom, eps), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a_s,
                                                                                  0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1)


def segment_distance_reference(p1, q1, p2, q2, n: int = 2001) -> float:
    """Brute-force scalar reference: min over a dense grid of both segments' parameters."""
    s = np.linspace(0.0, 1.0, n)
    a = p1 + s[:, None] * (np.asarray(q1) - p1)
    b = p2 + s[:, None] * (np.asarray(q2) - p2)
    # Minimising over t exactly for each sampled point of the first segment.
    d2 = np.asarray(q2) - p2
    t = np.clip(((a - p2) @ d2) / max(float(d2 @ d2), 1e-12), 0.0, 1.0)
    best = np.linalg.norm(a - (p2 + t[:, None] * d2), axis=1).min()
    return float(min(best, np.linalg.norm(b[:, None] - a[None], axis=2).min()))


@lru_cache(maxsize=8)
def _pairs(hand: HandModel) -> tuple[list[tuple[int, int]], list[int]]:
    """(capsule-bearing non-adjacent link pairs, capsule links not adjacent to the palm)."""
    adjacent = {(j.parent, j.child) for j in hand.joints} | {(j.child, j.parent)
                                                             for j in hand.joints}
    with_caps = [i for i, link in enumerate(hand.links) if link.capsules and i != 0]
    pairs = [(i, j) for i in with_caps for j in with_caps if i < j and (i, j) not in adjacent]
    palm_links = [i for i in with_caps if (0, i) not in adjacent]
    return pairs, palm_links


def _capsules_palm(hand: HandModel, link: int, frames: np.ndarray):
    """Capsule segment ends (K, c, 3) and radii (c,) of one link in the palm frame."""
    caps = hand.links[link].capsules
    a = np.stack([c.a for c in caps])
    b = np.stack([c.b for c in caps])
    rot, t = frames[:, link, :3, :3], frames[:, link, None, :3, 3]
    pa = a @ np.swapaxes(rot, -1, -2) + t
    pb = b @ np.swapaxes(rot, -1, -2) + t
    return pa, pb, np.array([c.radius for c in caps])


def self_collision_margin(hand: HandModel, link_frames: np.ndarray) -> np.ndarray:
    """``(K,)`` smallest clearance, m, between non-adjacent links (negative = overlap), for
    ``link_frames (K, n_links, 4, 4)``. ``+inf`` when there is no pair to test."""
    frames = np.asarray(link_frames, dtype=float)
    k = frames.shape[0]
    pairs, palm_links = _pairs(hand)
    best = np.full(k, np.inf)
    cache = {}
    for i in {x for p in pairs for x in p} | set(palm_links):
        cache[i] = _capsules_palm(hand, i, frames)
    for i, j in pairs:
        ai, bi, ri = cache[i]
        aj, bj, rj = cache[j]
        d = segment_distance(ai[:, :, None], bi[:, :, None], aj[:, None], bj[:, None])
        best = np.minimum(best, (d - ri[:, None] - rj[None, :]).min(axis=(1, 2)))
    if palm_links and hand.links[0].shapes:
        s = np.linspace(0.0, 1.0, PALM_AXIS_SAMPLES)[:, None]
        pts, radii = [], []
        for i in palm_links:
            a, b, r = cache[i]
            pts.append((a[:, :, None] + s * (b - a)[:, :, None]).reshape(k, -1, 3))
            radii.append(np.repeat(r, PALM_AXIS_SAMPLES))
        p = np.concatenate(pts, axis=1)
        rad = np.concatenate(radii)
        d = link_distance(hand, 0, p, frames[:, 0]) - rad
        best = np.minimum(best, d.min(axis=1))
    return best


def self_collision(hand: HandModel, link_frames: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """``(K,)`` bool: some non-adjacent link pair is closer than ``margin`` m (default: overlaps)."""
    return self_collision_margin(hand, link_frames) < margin
