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

import numpy as np
from scipy.spatial import cKDTree

from fgs.hand.model import HandModel
from fgs.hand.shapes import sd_shape


def _bounding_radius(shape) -> float:
    if shape.type == "box":
        return float(np.linalg.norm(shape.size) / 2)
    if shape.type == "cylinder":
        return float(np.hypot(shape.radius, shape.length / 2))
    return float(shape.radius)


class CloudClearance:
    """Per-link clearance of hand postures against a fixed cloud.

    hand  : the :class:`fgs.hand.HandModel` whose collision shapes are tested
    cloud : (n, 3) float64, m, object frame
    reach : m, clearances larger than this are reported as ``+inf``
    """

    def __init__(self, hand: HandModel, cloud: np.ndarray, reach: float = 0.005,
                 normals: np.ndarray | None = None) -> None:
        self.hand = hand
        self.cloud = np.asarray(cloud, dtype=float).reshape(-1, 3)
        self.normals = None if normals is None else np.asarray(normals, float).reshape(-1, 3)
        self.tree = cKDTree(self.cloud) if len(self.cloud) else None
        self.reach = float(reach)
        self.shapes = [(li, s, _bounding_radius(s)) for li, link in enumerate(hand.links)
                       for s in link.shapes]

    def _near(self, frames: np.ndarray, li: int, shape, radius: float):
        """Cloud points near one shape of link ``li`` in each of B postures: ``(owner (k,),
        point index (k,), signed distance (k,))``, or None."""
        b = len(frames)
        shape2obj = frames[:, li] @ shape.shape2link  # (B, 4, 4)
        lists = self.tree.query_ball_point(shape2obj[:, :3, 3], radius + self.reach)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=b)
        if not counts.any():
            return None
        idx = np.fromiter((i for x in lists for i in x), dtype=np.int64, count=int(counts.sum()))
        owner = np.repeat(np.arange(b), counts)
        r = shape2obj[owner, :3, :3]
        local = np.einsum("kji,kj->ki", r, self.cloud[idx] - shape2obj[owner, :3, 3])
        return owner, idx, sd_shape(shape, local)

    def __call__(self, link2obj: np.ndarray, links: np.ndarray | None = None) -> np.ndarray:
        """``(B, n_links)`` clearance, m, of postures ``link2obj (B, n_links, 4, 4)``; links not
        in ``links`` (indices; None = all) and links without shapes get ``+inf``."""
        frames = np.asarray(link2obj, dtype=float)
        b = len(frames)
        out = np.full((b, self.hand.n_links), np.inf)
        if self.tree is None or b == 0:
            return out
        wanted = set(range(self.hand.n_links)) if links is None else {int(i) for i in links}
        for li, shape, radius in self.shapes:
            if li not in wanted:
                continue
            near = self._near(frames, li, shape, radius)
            if near is None:
                continue
            owner, _, d = near
            best = np.full(b, np.inf)
            np.minimum.at(best, owner, d)
            best[best > self.reach] = np.inf
            out[:, li] = np.minimum(out[:, li], best)
        return out

    def touch_angle(self, link2obj: np.ndarray, links, normals_out: np.ndarray,
                    touch: float) -> np.ndarray:
        """``(B, len(links))`` rad: the largest angle between the cloud normal of any point
        within ``touch`` (m, signed distance) of link ``links[f]`` and ``normals_out[:, f]``
        (B, F, 3) — how differently from its planned contact a finger touches the object
        (0 when it touches nothing; needs the cloud's normals)."""
        frames = np.asarray(link2obj, dtype=float)
        b = len(frames)
        out = np.zeros((b, len(links)))
        if self.tree is None or self.normals is None or b == 0:
            return out
        for f, li in enumerate(links):
            for shape_link, shape, radius in self.shapes:
                if shape_link != li:
                    continue
                near = self._near(frames, li, shape, radius)
                if near is None:
                    continue
                owner, idx, d = near
                hit = d <= touch
                cos = np.einsum("ki,ki->k", self.normals[idx[hit]], normals_out[owner[hit], f])
                worst = np.full(b, 1.0)
                np.minimum.at(worst, owner[hit], cos)
                out[:, f] = np.maximum(out[:, f], np.arccos(np.clip(worst, -1.0, 1.0)))
        return out


def clearance_reference(hand: HandModel, cloud: np.ndarray, link2obj: np.ndarray) -> np.ndarray:
    """Scalar reference of :class:`CloudClearance` for ONE posture ``(n_links, 4, 4)``: the
    signed distance of every cloud point to every link, minimised (no tree, no cut-off)."""
    out = np.full(hand.n_links, np.inf)
    for li, link in enumerate(hand.links):
        for shape in link.shapes:
            s2o = link2obj[li] @ shape.shape2link
            local = (np.asarray(cloud, float) - s2o[:3, 3]) @ s2o[:3, :3]
            out[li] = min(out[li], float(sd_shape(shape, local).min()))
    return out


__all__ = ["CloudClearance", "clearance_reference"]
