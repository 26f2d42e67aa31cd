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
#: Spacing (m) of the surface points that refine pairs involving a distal link, and the number
#: of postures processed per chunk (keeps the temporaries in cache).
SURFACE_SPACING = 0.005
SURFACE_CHUNK = 256
#: Surface points sticking out of their capsule by less than this (m) are not refined.
SURFACE_MIN_OVERSHOOT = 0.0005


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


def support(shape: Shape, u_shape: np.ndarray) -> np.ndarray:
    """``(...,)`` m: the support function max_x x·u of a centred shape over unit directions
    ``u_shape (..., 3)`` in its frame (the shapes are symmetric, so min_x x·u = −support)."""
    u = np.asarray(u_shape, float)
    if shape.type == "box":
        return np.abs(u) @ (np.asarray(shape.size, float) / 2)
    if shape.type == "cylinder":
        return shape.radius * np.hypot(u[..., 0], u[..., 1]) + shape.length / 2 * np.abs(u[..., 2])
    return np.full(u.shape[:-1], float(shape.radius))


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
    """Scalar reference: the minimum over ``n`` points of the first segment of the exact
    point-to-segment distance to the second (error O((|q1 - p1| / n)^2))."""
    p1, q1, p2, q2 = (np.asarray(x, dtype=float) for x in (p1, q1, p2, q2))
    a = p1 + np.linspace(0.0, 1.0, n)[:, None] * (q1 - p1)
    d2 = q2 - p2
    t = np.clip(((a - p2) @ d2) / max(float(d2 @ d2), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(a - (p2 + t[:, None] * d2), axis=1).min())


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
    pair_clear: dict[tuple[int, int], np.ndarray] = {}
    if tab.pair_i.size:
        mid = (pa + pb) / 2
        bound = np.linalg.norm(tab.b - tab.a, axis=1) / 2 + tab.radius  # (C,)
        gap = np.linalg.norm(mid[tab.pair_i] - mid[tab.pair_j], axis=-1)  # (P, K)
        gap -= (bound[tab.pair_i] + bound[tab.pair_j])[:, None]
        near_p, near_k = np.nonzero(gap < BOUND_CLEARANCE)
        if near_p.size:
            ci, cj = tab.pair_i[near_p], tab.pair_j[near_p]
            d = segment_distance(pa[ci, near_k], pb[ci, near_k], pa[cj, near_k], pb[cj, near_k])
            d -= tab.radius[ci] + tab.radius[cj]
            np.minimum.at(best, near_k, d)
            li, lj = tab.link[ci], tab.link[cj]
            for x, y in set(zip(li.tolist(), lj.tolist(), strict=True)):
                sel = (li == x) & (lj == y)
                arr = pair_clear.setdefault((x, y), np.full(k, np.inf))
                np.minimum.at(arr, near_k[sel], d[sel])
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
            links = tab.link[tab.palm][near[1]]
            for x in np.unique(links).tolist():
                arr = pair_clear.setdefault((0, x), np.full(k, np.inf))
                np.minimum.at(arr, near[2][links == x], d[links == x])
    _surface_refine(hand, rots, trans, best, pair_clear)
    return best


# --- surface-point refinement for the links the capsules describe loosely --------------------
def _primitive_surface(shape: Shape, spacing: float) -> np.ndarray:
    """Points (m, 3) on a primitive's surface at about ``spacing`` m, in the link frame."""
    def lin(extent: float) -> np.ndarray:
        return np.linspace(-extent / 2, extent / 2, max(2, int(np.ceil(extent / spacing)) + 1))

    pts = []
    if shape.type == "box":
        sx, sy, sz = shape.size
        for axis, ext in enumerate((sx, sy, sz)):
            others = [e for i, e in enumerate((sx, sy, sz)) if i != axis]
            u, v = np.meshgrid(lin(others[0]), lin(others[1]), indexing="ij")
            for sign in (-1.0, 1.0):
                face = np.zeros((u.size, 3))
                idx = [i for i in range(3) if i != axis]
                face[:, idx[0]], face[:, idx[1]] = u.ravel(), v.ravel()
                face[:, axis] = sign * ext / 2
                pts.append(face)
    elif shape.type == "cylinder":
        r, length = shape.radius, shape.length
        n_t = max(8, int(np.ceil(2 * np.pi * r / spacing)))
        th = np.linspace(0, 2 * np.pi, n_t, endpoint=False)
        for z in lin(length):
            pts.append(np.stack([r * np.cos(th), r * np.sin(th), np.full(n_t, z)], 1))
        for rho in np.linspace(0, r, max(2, int(np.ceil(r / spacing)) + 1))[:-1]:
            n_r = max(1, int(np.ceil(2 * np.pi * rho / spacing)))
            tr = np.linspace(0, 2 * np.pi, n_r, endpoint=False)
            for z in (-length / 2, length / 2):
                pts.append(np.stack([rho * np.cos(tr), rho * np.sin(tr), np.full(n_r, z)], 1))
    else:
        n = max(8, int(np.ceil(4 * np.pi * shape.radius ** 2 / spacing ** 2)))
        i = np.arange(n) + 0.5
        phi, th = np.arccos(1 - 2 * i / n), np.pi * (1 + 5 ** 0.5) * i
        pts.append(shape.radius * np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi),
                                            np.cos(phi)], 1))
    local = np.concatenate(pts)
    return local @ shape.shape2link[:3, :3].T + shape.shape2link[:3, 3]


def _point_capsule_distance(p: np.ndarray, caps) -> np.ndarray:
    """(n,) distance of points (n, 3) outside the union of ``caps`` (negative inside)."""
    d = np.full(len(p), np.inf)
    for c in caps:
        ab = c.b - c.a
        t = np.clip(((p - c.a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(p - (c.a + t[:, None] * ab), axis=1) - c.radius)
    return d


@dataclass(frozen=True)
class _SurfaceTable:
    """Per capsule-bearing link: the points of its primitives' outer surface that stick out of
    its capsules (link frame) and how far they stick out; the link pairs to refine."""

    points: dict[int, np.ndarray]
    overshoot: dict[int, float]
    pairs: tuple[tuple[int, int], ...]


@lru_cache(maxsize=8)
def _surface_table(hand: HandModel) -> _SurfaceTable:
    adjacent = {(j.parent, j.child) for j in hand.joints}
    adjacent |= {(c, p) for p, c in adjacent}
    points, overshoot = {}, {}
    # Only the distal links: their flat pad box is what a capsule covers worst, and the pairs
    # pybullet found overlapping while the capsules did not all involved a distal link.
    for i in hand.pad_links:
        link = hand.links[i]
        if not link.shapes or not link.capsules:
            continue
        pts = np.concatenate([_primitive_surface(sh, SURFACE_SPACING) for sh in link.shapes])
        pts = pts[link_distance(hand, i, pts, np.eye(4)) > -1e-9]  # outer surface only
        out = _point_capsule_distance(pts, link.capsules)
        points[i] = pts[out > SURFACE_MIN_OVERSHOOT]
        overshoot[i] = float(max(out.max(), 0.0))
    others = [i for i, link in enumerate(hand.links) if link.shapes]
    pairs = tuple(sorted({(min(a, b), max(a, b)) for b in points for a in others
                          if a != b and (a, b) not in adjacent and points[b].size}))
    return _SurfaceTable(points, overshoot, pairs)


def _points_into(hand: HandModel, pts: np.ndarray, a: int, b: int, rots: np.ndarray,
                 trans: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """(M,) smallest signed distance of link ``a``'s points ``pts`` (a frame) to link ``b``'s
    primitives, for postures ``ks``."""
    out = np.full(ks.size, np.inf)
    if pts.size == 0 or not hand.links[b].shapes:
        return out
    for lo in range(0, ks.size, SURFACE_CHUNK):
        kk = ks[lo: lo + SURFACE_CHUNK]
        ra, ta, rb, tb = rots[a, kk], trans[a, kk], rots[b, kk], trans[b, kk]
        # a-frame -> b-frame: R_b^T (R_a p + t_a - t_b); then into each shape frame, composed
        # so that the (m, n, 3) points are transformed once per shape.
        rel = np.swapaxes(rb, -1, -2) @ ra  # (m, 3, 3)
        off = np.einsum("mji,mj->mi", rb, ta - tb)  # (m, 3)
        d = None
        for sh in hand.links[b].shapes:
            r, t = sh.shape2link[:3, :3], sh.shape2link[:3, 3]
            rel_s = r.T @ rel  # (m, 3, 3)
            off_s = (off - t) @ r  # (m, 3)
            ds = sd_shape(sh, pts @ np.swapaxes(rel_s, -1, -2) + off_s[:, None, :])
            d = ds if d is None else np.minimum(d, ds)
        out[lo: lo + kk.size] = d.min(axis=1)
    return out


def _surface_refine(hand: HandModel, rots: np.ndarray, trans: np.ndarray, best: np.ndarray,
                    pair_clearance: dict[tuple[int, int], np.ndarray]) -> None:
    """Lower ``best`` (K,) in place where the parts of a link's primitives that stick out of its
    capsule penetrate another link. Only postures whose envelope clearance for the pair is
    below the links' overshoot are examined (``pair_clearance[(a, b)]`` (K,))."""
    tab = _surface_table(hand)
    for a, b in tab.pairs:
        clear = pair_clearance.get((a, b))
        if clear is None:
            continue
        reach = tab.overshoot.get(a, 0.0) + tab.overshoot.get(b, 0.0)
        ks = np.flatnonzero(clear < reach)
        if ks.size == 0:
            continue
        depth = np.full(ks.size, np.inf)
        for x, y in ((a, b), (b, a)):
            if x in tab.points:
                depth = np.minimum(depth, _points_into(hand, tab.points[x], x, y, rots, trans, ks))
        hit = depth < 0
        np.minimum.at(best, ks[hit], depth[hit])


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
