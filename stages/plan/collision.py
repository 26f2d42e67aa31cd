"""The hand against the whole object cloud: per-link clearance of B postures, with a kd-tree.

Final check (c) (docs/plan.md) asks whether the hand, posed where the fit puts it, keeps clear of
the object. The planner only has the cloud, so the clearance of a link is the smallest signed
distance (m, negative inside) of any cloud point to the link's collision shapes. Every cloud
point counts (no thinning: a thinned cloud lets a palm slip into concave parts between points);
a kd-tree gathers, per collision shape, only the points within the shape's bounding sphere plus
the distance that matters (``reach``), so the cost follows the hand's neighbourhood, not the
cloud's size. Points farther than that leave the clearance at ``+inf`` ("clear by more than
``reach``").
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.spatial import cKDTree

from fgs.hand.model import HandModel
from fgs.hand.shapes import sd_shape, support
from fgs.plan.distance_grid import DistanceGrid, cloud_spacing


def core_spheres(shape, depth: float = 0.0) -> tuple[np.ndarray, float]:
    """Spheres inside a shape, ``(centres (m, 3) in the shape frame, radius)``: every point
    within one of them lies deeper than ``depth`` (m) inside the shape, so a cloud point there
    is a collision without computing any distance. The centres run along the shape's long
    axes, one radius apart (no spheres when the shape is thinner than ``depth``)."""
    if shape.type == "sphere":
        r = shape.radius - depth
        return (np.zeros((1, 3)), r) if r > 0 else (np.zeros((0, 3)), 0.0)
    if shape.type == "box":
        half = np.asarray(shape.size, float) / 2
    else:  # a cylinder: the box inscribed in it (its cross-section's inscribed square)
        half = np.array([shape.radius / np.sqrt(2.0)] * 2 + [shape.length / 2])
    r = float(half.min()) - depth
    if r <= 0:
        return np.zeros((0, 3)), 0.0
    axes = [np.linspace(-(h - depth - r), h - depth - r, max(1, int(np.ceil(
        2 * (h - depth - r) / r)) + 1)) if h - depth - r > 0 else np.zeros(1) for h in half]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return grid, r


#: a shape with more core spheres than this is culled by groups of at most half as many first
GROUP_ABOVE = 32


def _groups(centres: np.ndarray, size: int) -> list[np.ndarray]:
    """Indices of ``centres (m, 3)`` in groups of at most ``size`` neighbours (halved at the
    median of the longest extent until small enough)."""
    if len(centres) <= size:
        return [np.arange(len(centres))]
    axis = np.ptp(centres, 0).argmax()
    order = np.argsort(centres[:, axis], kind="stable")
    half = len(order) // 2
    return [order[part][sub] for part in (slice(None, half), slice(half, None))
            for sub in _groups(centres[order[part]], size)]


def _core_groups(shape, depth: float):
    """:func:`core_spheres` ``(centres, r)`` and, for a shape with more than ``GROUP_ABOVE``
    spheres, ``(group centres (g, 3), group radii (g,), group of each sphere (m,))``: every
    sphere of a group lies inside the group's sphere (else None)."""
    centres, r = core_spheres(shape, depth)
    if len(centres) <= GROUP_ABOVE:
        return centres, r, None
    parts = _groups(centres, GROUP_ABOVE // 2)
    member = np.empty(len(centres), np.int64)
    g_centre = np.empty((len(parts), 3))
    g_radius = np.empty(len(parts))
    for k, idx in enumerate(parts):
        member[idx] = k
        g_centre[k] = centres[idx].mean(0)
        g_radius[k] = np.linalg.norm(centres[idx] - g_centre[k], axis=1).max() + r
    return centres, r, (g_centre, g_radius, member)


def g_radius_bound(g_radius: np.ndarray, b: int) -> np.ndarray:
    """``(b * g,)``: the group radii per posture, grown by 1 nm for the rounding of placing the
    groups (a group is skipped only when the grid proves it clear by more than that)."""
    return np.tile(g_radius + 1e-9, b)


def _bounding_radius(shape) -> float:
    if shape.type == "box":
        return float(np.linalg.norm(shape.size) / 2)
    if shape.type == "cylinder":
        return float(np.hypot(shape.radius, shape.length / 2))
    return float(shape.radius)


#: a touched point whose normal's cosine to the contact normal is below this faces away from
#: the finger (see CloudClearance.touch_angle)
BACK_FACE_COS = -1e-9


def _patch_distance(shape, local: np.ndarray, normal_local: np.ndarray, d_point: np.ndarray,
                    patch: float) -> np.ndarray:
    """``(k,)`` m: a lower bound on the distance of a shape to the disc of radius ``patch``
    around each cloud point (``local (k, 3)`` in the shape frame, its unit normal
    ``normal_local (k, 3)``) in its tangent plane; ``d_point (k,)`` the point's own signed
    distance. The larger of the plane's unsigned distance to the shape (negative when the shape
    crosses the plane) and the point's distance less the radius, capped by the point's: never
    below ``d_point − patch``, never above ``d_point``. Unsigned, so a link on the far side of
    a thin part, or facing a flipped normal, is measured to the plane as well."""
    height = np.abs(np.einsum("ki,ki->k", local, normal_local)) - support(shape, normal_local)
    return np.minimum(np.maximum(height, d_point - patch), d_point)


class CloudClearance:
    """Per-link clearance of hand postures against a fixed cloud.

    hand    : the :class:`fgs.hand.HandModel` whose collision shapes are tested
    cloud   : (n, 3) float64, m, object frame
    reach   : m, clearances larger than this are reported as ``+inf``
    normals : (n, 3) outward unit normals of the cloud (for :meth:`touch_angle` and ``patch``)
    patch   : m, or ``"spacing"`` for :func:`cloud_spacing` of the cloud; > 0 with ``normals``:
              the clearance of the links ``__call__`` is told is taken
              to the surface the cloud samples, each point standing for the disc of this
              radius in its tangent plane (:func:`_patch_distance`), not to the points alone:
              between the points of a flat face a link parallel to it is nearer the face than
              any point (a 4 mm grid leaves a cylinder of radius 5 mm, 0.9 mm above the face
              and halfway between two rows, 1.23 mm from every point)
    """

    def __init__(self, hand: HandModel, cloud: np.ndarray, reach: float = 0.005,
                 normals: np.ndarray | None = None, patch: float | str = 0.0) -> None:
        self.hand = hand
        self.cloud = np.asarray(cloud, dtype=float).reshape(-1, 3)
        self.normals = None if normals is None else np.asarray(normals, float).reshape(-1, 3)
        self.tree = cKDTree(self.cloud) if len(self.cloud) else None
        self.reach = float(reach)
        if self.normals is None:
            self.patch = 0.0
        elif patch == "spacing":
            self.patch = cloud_spacing(self.cloud, tree=self.tree)
        else:
            self.patch = float(patch)
        self.shapes = [(li, s, _bounding_radius(s)) for li, link in enumerate(hand.links)
                       for s in link.shapes]
        self._core_sets: dict[tuple, tuple] = {}
        self._grid: DistanceGrid | None = None

    def deep(self, link2obj: np.ndarray, links, depth: np.ndarray,
             first: bool = True) -> np.ndarray:
        """``(B,)`` the first link of ``links`` with a cloud point deeper than its ``depth[i]``
        (m) inside one of its shapes' :func:`core_spheres`, else −1: a collision found from
        distances to the cloud alone (the common case of a hand deep in the object), with no
        point lists: the :class:`DistanceGrid` settles most spheres, the kd-tree the rest.
        ``first=False``: some such link, not necessarily the first (the same postures are
        found): the shapes with many spheres (the plates) are tested last, so a posture found
        by another shape skips them.

        A shape with many spheres (a thin plate has hundreds) is first tested by groups of
        neighbouring spheres: a group whose bounding sphere the grid puts clear of the cloud
        holds no point in any of its spheres, so only the spheres of the other groups are
        tested, and only for the postures that have such a group. The spheres that are tested
        are placed with the same arithmetic as before, so the answer is the same."""
        frames = np.asarray(link2obj, dtype=float)
        b = len(frames)
        out = np.full(b, -1, np.int64)
        if self.tree is None or b == 0:
            return out
        grid = self.distance_grid()
        tests = []
        for li, d in zip(links, depth, strict=True):
            for shape_link, shape, _ in self.shapes:
                if shape_link != li:
                    continue
                key = (id(shape), float(d))
                if key not in self._core_sets:
                    self._core_sets[key] = _core_groups(shape, float(d))
                tests.append((li, shape, *self._core_sets[key]))
        if not first:
            tests.sort(key=lambda t: t[4] is not None)  # stable: else the links' order
        for li, shape, centres, r, groups in tests:
            todo = np.flatnonzero(out < 0)
            if not len(centres) or not todo.size:
                continue
            s2o = frames[todo, li] @ shape.shape2link
            test = None
            if groups is not None:
                g_centre, g_radius, member = groups
                around = g_centre @ s2o[:, :3, :3].transpose(0, 2, 1) + s2o[:, None, :3, 3]
                near = (grid.bounds(around.reshape(-1, 3))[0] <= g_radius_bound(
                    g_radius, len(todo))).reshape(len(todo), -1)
                some = near.any(1)
                todo, s2o = todo[some], s2o[some]
                if not todo.size:
                    continue
                test = near[some][:, member].reshape(-1)  # (postures x spheres)
            world = centres @ s2o[:, :3, :3].transpose(0, 2, 1) + s2o[:, None, :3, 3]
            world = world.reshape(-1, 3)
            hit = np.zeros(len(world), bool)
            rows = np.arange(len(world)) if test is None else np.flatnonzero(test)
            lower, upper = grid.bounds(world[rows])
            hit[rows[upper < r]] = True
            ask = rows[(upper >= r) & (lower <= r)]
            if ask.size:
                # inside the band lower is finite: the query lies inside the grid
                lower, upper = grid.refine(world[ask])
                hit[ask[upper < r]] = True
                ask = ask[(upper >= r) & (lower <= r)]
            if ask.size:
                # The band the grid cannot settle: a nearest-neighbour query bounded just
                # above r, then the closed ball |p − c|² ≤ r² on the point it found (the
                # tree squares its bound, so its own cut is a float step or two wider).
                near_d, idx = self.tree.query(world[ask], k=1,
                                              distance_upper_bound=np.nextafter(r, np.inf))
                found = np.isfinite(near_d)
                d2 = ((world[ask[found]] - self.cloud[idx[found]]) ** 2).sum(1)
                hit[ask[found]] = d2 <= r * r
            hit = hit.reshape(len(todo), -1).any(1)
            out[todo[hit]] = li
        return out

    def distance_grid(self) -> DistanceGrid:
        """The cloud's :class:`DistanceGrid` (built on first use), margined for every shape's radius."""
        if self._grid is None:
            # A core sphere lies inside its shape, so the largest bounding radius bounds
            # every radius deep() asks about.
            margin = max(r for _, s, r in self.shapes)
            self._grid = DistanceGrid(self.cloud, margin, tree=self.tree)
        return self._grid

    def _near(self, frames: np.ndarray, li: int, shape, radius: float, patch: float = 0.0):
        """Cloud points near one shape of link ``li`` in each of B postures: ``(owner (k,),
        point index (k,), signed distance (k,))``, or None; with ``patch`` > 0 the distance is
        to each point's tangent disc (:func:`_patch_distance`)."""
        b = len(frames)
        shape2obj = frames[:, li] @ shape.shape2link  # (B, 4, 4)
        lists = self.tree.query_ball_point(shape2obj[:, :3, 3], radius + self.reach + patch)
        counts = np.fromiter(map(len, lists), dtype=np.int64, count=b)
        if not counts.any():
            return None
        # chain.from_iterable walks the lists in C: a generator expression here cost ~3 s per
        # 100 plane runs (26 M indices) in Python frames
        idx = np.fromiter(chain.from_iterable(lists), dtype=np.int64, count=int(counts.sum()))
        owner = np.repeat(np.arange(b), counts)
        r = shape2obj[owner, :3, :3]
        local = np.einsum("kji,kj->ki", r, self.cloud[idx] - shape2obj[owner, :3, 3])
        d = sd_shape(shape, local)
        if patch > 0:
            d = _patch_distance(shape, local, np.einsum("kji,kj->ki", r, self.normals[idx]), d,
                                patch)
        return owner, idx, d

    def __call__(self, link2obj: np.ndarray, links: np.ndarray | None = None,
                 surface: np.ndarray | None = None) -> np.ndarray:
        """``(B, n_links)`` clearance, m, of postures ``link2obj (B, n_links, 4, 4)``; links not
        in ``links`` (indices; None = all) and links without shapes get ``+inf``. Links in
        ``surface`` (indices; None = all) are measured to the points' tangent discs when the
        clearance has a ``patch``, the others to the points."""
        frames = np.asarray(link2obj, dtype=float)
        b = len(frames)
        out = np.full((b, self.hand.n_links), np.inf)
        if self.tree is None or b == 0:
            return out
        wanted = set(range(self.hand.n_links)) if links is None else {int(i) for i in links}
        disc = wanted if surface is None else {int(i) for i in surface}
        for li, shape, radius in self.shapes:
            if li not in wanted:
                continue
            near = self._near(frames, li, shape, radius, self.patch if li in disc else 0.0)
            if near is None:
                continue
            owner, _, d = near
            best = np.full(b, np.inf)
            np.minimum.at(best, owner, d)
            best[best > self.reach] = np.inf
            out[:, li] = np.minimum(out[:, li], best)
        return out

    def touch_angle(self, link2obj: np.ndarray, links, normals_out: np.ndarray,
                    touch: float, back_faces: bool = False) -> np.ndarray:
        """``(B, len(links))`` rad: the largest angle between the cloud normal of any point
        within ``touch`` (m, signed distance) of link ``links[f]`` and ``normals_out[:, f]``
        (B, F, 3) — how differently from its planned contact a finger touches the object
        (0 when it touches nothing; needs the cloud's normals).

        A point whose normal turns more than 90° from the contact's faces away from the
        finger. On a complete surface they are the far side of a part thinner than the touch
        band, which the link cannot land on from this side, so they do not count. On a one-sided
        cloud (a scan, ``back_faces=True``) they count: there such a point is observed surface
        seen from the other side, and the link lies behind it, where the object may go on.
        """
        return self.touch(link2obj, links, touch, normals_out, back_faces, points=False)[0]

    def touch(self, link2obj: np.ndarray, links, touch: float, normals_out: np.ndarray,
              back_faces: bool = False, points: bool = True
              ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """``(angle (B, F), points (B, F, 3), normals (B, F, 3))``: :meth:`touch_angle` and,
        with ``points``, :meth:`touch_points` (else None, None) from one search of the cloud
        points near the links (the final check asks for both about the same postures)."""
        frames = np.asarray(link2obj, dtype=float)
        b, f_n = len(frames), len(links)
        ang = np.zeros((b, f_n))
        pts = np.full((b, f_n, 3), np.nan) if points else None
        nrm = np.full((b, f_n, 3), np.nan) if points else None
        if self.tree is None or self.normals is None or b == 0:
            return ang, pts, nrm
        best = np.full((b, f_n), np.inf)
        for f, owner, idx, d in self._touching(frames, links, touch, normals_out, back_faces):
            cos = np.einsum("ki,ki->k", self.normals[idx], normals_out[owner, f])
            worst = np.full(b, 1.0)
            np.minimum.at(worst, owner, cos)
            ang[:, f] = np.maximum(ang[:, f], np.arccos(np.clip(worst, -1.0, 1.0)))
            if points:
                self._nearest(f, owner, idx, d, best, pts, nrm)
        return ang, pts, nrm

    def _nearest(self, f: int, owner: np.ndarray, idx: np.ndarray, d: np.ndarray,
                 best: np.ndarray, pts: np.ndarray, nrm: np.ndarray) -> None:
        """Keep in ``pts, nrm [:, f]`` each owner's point nearest the link (``best`` (B, F)
        the distances so far), over one shape's touching points."""
        # the smallest distance per owner: sort by (owner, d), first of each owner
        order = np.lexsort((d, owner))
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]] \
            if order.size else order
        better = d[first] < best[owner[first], f]
        hit, who = first[better], owner[first][better]
        best[who, f] = d[hit]
        pts[who, f], nrm[who, f] = self.cloud[idx[hit]], self.normals[idx[hit]]

    def _touching(self, frames: np.ndarray, links, touch: float, normals_out, back_faces: bool):
        """Per link ``links[f]`` and shape: ``(f, owner, point index, signed distance)`` of the
        cloud points within ``touch`` (m) of it, leaving out, with ``normals_out (B, F, 3)`` and
        not ``back_faces``, those whose normal faces away from the finger's contact normal."""
        for f, li in enumerate(links):
            for shape_link, shape, radius in self.shapes:
                if shape_link != li:
                    continue
                near = self._near(frames, li, shape, radius)
                if near is None:
                    continue
                owner, idx, d = near
                keep = d <= touch
                if normals_out is not None and not back_faces:
                    keep &= np.einsum("ki,ki->k", self.normals[idx],
                                      normals_out[owner, f]) > BACK_FACE_COS
                yield f, owner[keep], idx[keep], d[keep]

    def touch_points(self, link2obj: np.ndarray, links, touch: float,
                     normals_out: np.ndarray | None = None, back_faces: bool = False
                     ) -> tuple[np.ndarray, np.ndarray]:
        """``(points (B, F, 3), normals (B, F, 3))``: for each link ``links[f]`` the cloud
        point nearest to it (signed: the deepest inside it) among those within ``touch`` (m),
        with its normal: where the simulator, which takes a link's closest point to the object
        as its contact, will find the finger touching; NaN where no point is that close (needs
        the cloud's normals). With ``normals_out (B, F, 3)`` (each finger's contact normal)
        points facing away from it do not count, as in :meth:`touch_angle`, unless
        ``back_faces``."""
        frames = np.asarray(link2obj, dtype=float)
        b, f_n = len(frames), len(links)
        pts = np.full((b, f_n, 3), np.nan)
        nrm = np.full((b, f_n, 3), np.nan)
        if self.tree is None or self.normals is None or b == 0:
            return pts, nrm
        best = np.full((b, f_n), np.inf)
        for f, owner, idx, d in self._touching(frames, links, touch, normals_out, back_faces):
            self._nearest(f, owner, idx, d, best, pts, nrm)
        return pts, nrm


def clearance_reference(hand: HandModel, cloud: np.ndarray, link2obj: np.ndarray,
                        normals: np.ndarray | None = None, patch: float = 0.0) -> np.ndarray:
    """Reference of :class:`CloudClearance` for ONE posture ``(n_links, 4, 4)``: the signed
    distance of every cloud point (with ``normals`` and ``patch``: of its tangent disc,
    :func:`_patch_distance`, whose geometry tests/test_collision.py checks against sampled
    discs) to every link, minimised (no tree, no cut-off, no gathering radius)."""
    pts = np.asarray(cloud, float)
    out = np.full(hand.n_links, np.inf)
    for li, link in enumerate(hand.links):
        for shape in link.shapes:
            s2o = link2obj[li] @ shape.shape2link
            local = (pts - s2o[:3, 3]) @ s2o[:3, :3]
            d = sd_shape(shape, local)
            if normals is not None and patch > 0:
                d = _patch_distance(shape, local, np.asarray(normals, float) @ s2o[:3, :3], d,
                                    patch)
            out[li] = min(out[li], float(d.min()))
    return out


__all__ = ["CloudClearance", "clearance_reference"]
