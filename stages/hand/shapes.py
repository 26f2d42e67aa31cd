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

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from fgs.hand.model import HandModel, Shape

#: Points per capsule axis used against the palm's primitives.
PALM_AXIS_SAMPLES = 6
#: Margins above this (m) are reported as this value: beyond it only bounds are evaluated.
BOUND_CLEARANCE = 0.01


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
def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance (...,) between segments p1–q1 and p2–q2 (each (..., 3)); closest points after
    Ericson, Real-Time Collision Detection §5.1.9, vectorised (branches become ``where``)."""
    eps = 1e-12
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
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


@dataclass(frozen=True)
class _CapsuleTable:
    """All capsules of a hand flattened: owning link, ends in the link frame, radius; the
    capsule pairs to test against each other and the capsules to test against the palm."""

    link: np.ndarray  # (C,) int
    a: np.ndarray  # (C, 3)
    b: np.ndarray  # (C, 3)
    radius: np.ndarray  # (C,)
    pair_i: np.ndarray  # (P,) capsule index
    pair_j: np.ndarray  # (P,)
    palm: np.ndarray  # (Cp,) capsule index


@lru_cache(maxsize=8)
def _capsule_table(hand: HandModel) -> _CapsuleTable:
    adjacent = {(j.parent, j.child) for j in hand.joints}
    adjacent |= {(c, p) for p, c in adjacent}
    link, a, b, rad = [], [], [], []
    for i, lk in enumerate(hand.links):
        if i == 0:
            continue  # the palm is tested through its primitives
        for c in lk.capsules:
            link.append(i)
            a.append(c.a)
            b.append(c.b)
            rad.append(c.radius)
    link_arr = np.array(link, dtype=int)
    pi, pj = [], []
    for x in range(len(link)):
        for y in range(x + 1, len(link)):
            if link[x] != link[y] and (link[x], link[y]) not in adjacent:
                pi.append(x)
                pj.append(y)
    palm = [x for x in range(len(link)) if (0, link[x]) not in adjacent]
    return _CapsuleTable(link_arr, np.array(a).reshape(-1, 3), np.array(b).reshape(-1, 3),
                         np.array(rad), np.array(pi, dtype=int), np.array(pj, dtype=int),
                         np.array(palm, dtype=int))


def self_collision_margin_chain(hand: HandModel, rots: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """:func:`self_collision_margin` on :func:`fgs.hand.kinematics.chain`'s arrays
    ``rots (n_links, K, 3, 3)``, ``trans (n_links, K, 3)``.

    Exact distances are computed only where cheap bounds (a sphere around each capsule, the
    palm's bounding box) allow contact; elsewhere the margin is the bound, clipped at
    ``BOUND_CLEARANCE``: the result is exact wherever it is below that clearance.
    """
    tab = _capsule_table(hand)
    k = trans.shape[1]
    best = np.full(k, BOUND_CLEARANCE)
    if tab.link.size == 0:
        return best
    r, t = rots[tab.link], trans[tab.link]  # (C, K, 3, 3), (C, K, 3)
    pa = np.einsum("ckij,cj->cki", r, tab.a) + t
    pb = np.einsum("ckij,cj->cki", r, tab.b) + t
    if tab.pair_i.size:
        mid = (pa + pb) / 2
        bound = np.linalg.norm(tab.b - tab.a, axis=1) / 2 + tab.radius  # (C,)
        gap = np.linalg.norm(mid[tab.pair_i] - mid[tab.pair_j], axis=-1)  # (P, K)
        gap -= (bound[tab.pair_i] + bound[tab.pair_j])[:, None]
        near_p, near_k = np.nonzero(gap < BOUND_CLEARANCE)
        if near_p.size:
            ci, cj = tab.pair_i[near_p], tab.pair_j[near_p]
            d = segment_distance(pa[ci, near_k], pb[ci, near_k], pa[cj, near_k], pb[cj, near_k])
            np.minimum.at(best, near_k, d - tab.radius[ci] - tab.radius[cj])
    if tab.palm.size and hand.links[0].shapes:
        lo, hi = _palm_box(hand)
        s = np.linspace(0.0, 1.0, PALM_AXIS_SAMPLES)[:, None, None, None]
        a, b = pa[tab.palm], pb[tab.palm]  # (Cp, K, 3)
        pts = a[None] + s * (b - a)[None]  # (S, Cp, K, 3)
        rad = np.broadcast_to(tab.radius[tab.palm][None, :, None], pts.shape[:3])
        box = sd_box(pts - (lo + hi) / 2, hi - lo) - rad
        near = np.nonzero(box < BOUND_CLEARANCE)
        if near[0].size:
            d = link_distance(hand, 0, pts[near], np.eye(4)) - rad[near]
            np.minimum.at(best, near[2], d)
    return best


@lru_cache(maxsize=8)
def _palm_box(hand: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo (3,), hi (3,)) of the palm's primitives, palm frame."""
    from fgs.hand.urdf import shape_corners

    pts = np.concatenate([shape_corners(s) for s in hand.links[0].shapes])
    return pts.min(axis=0), pts.max(axis=0)


def self_collision_margin(hand: HandModel, link_frames: np.ndarray) -> np.ndarray:
    """``(K,)`` smallest clearance, m, between non-adjacent links (negative = overlap), for
    ``link_frames (K, n_links, 4, 4)``; exact below ``BOUND_CLEARANCE``, else that value."""
    frames = np.asarray(link_frames, dtype=float)
    rots = np.ascontiguousarray(frames[..., :3, :3].transpose(1, 0, 2, 3))
    trans = np.ascontiguousarray(frames[..., :3, 3].transpose(1, 0, 2))
    return self_collision_margin_chain(hand, rots, trans)


def self_collision(hand: HandModel, link_frames: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """``(K,)`` bool: some non-adjacent link pair is closer than ``margin`` m (default: overlaps)."""
    return self_collision_margin(hand, link_frames) < margin
