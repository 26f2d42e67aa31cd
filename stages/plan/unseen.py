"""The space a depth camera could not see: behind the observed surface along every ray.

A scan tells free space from unknown space. Along the ray of a pixel with a return, the space
in front of the measured surface is free (the ray passed through it) and the space behind it
is *unseen*: the object may go on there. Check (c) of the final check (docs/fit.md, "The hand in
unseen space") treats that space as possibly occupied for the links that must not touch the
object. A point is **in unseen space** when, in *every* view,

* it projects into the image, onto a pixel with a return (inside the observed silhouette), and
* it lies farther from the camera than the measured depth of that pixel by more than
  ``margin`` (m; along the optical axis, the depth image's z).

One view that sees the point as free (in front of the surface, or outside the silhouette) makes
it free. Pixels without a return (background, or surface beyond the sensor's grazing limit)
count as free: the silhouette is the set of returned pixels, not dilated.

Pure numpy; the depth images and camera poses come from the sensor (:class:`fgs.sensor.core.Scan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UnseenSpace:
    """The views of a scan, for the depth-buffer test.

    depth   : (v, h, w) float64, m, z along each optical axis; NaN = no return
    obj2cam : (v, 4, 4) float64, object frame -> OpenCV camera frame
    fx, fy, cx, cy : pixels, shared by the views
    margin  : m, how far behind the measured surface a point must be to count as unseen
    """

    depth: np.ndarray
    obj2cam: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    margin: float = 0.005

    @classmethod
    def from_scan(cls, scan, margin: float = 0.005) -> UnseenSpace:
        """From a :class:`fgs.sensor.core.Scan` (its measured depth images)."""
        intr = scan.intrinsics
        depth = np.stack([scan.depth_image(v) for v in range(scan.n_views)])
        return cls(depth, np.linalg.inv(scan.cam2obj), intr.fx, intr.fy, intr.cx, intr.cy,
                   float(margin))

    @property
    def n_views(self) -> int:
        return len(self.depth)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """``(...,)`` bool: ``points (..., 3)`` (m, object frame) lie in unseen space."""
        pts = np.asarray(points, dtype=float)
        flat = pts.reshape(-1, 3)
        out = np.ones(len(flat), bool)
        _, h, w = self.depth.shape
        for v in range(self.n_views):
            todo = np.flatnonzero(out)
            if not todo.size:
                break
            pc = flat[todo] @ self.obj2cam[v, :3, :3].T + self.obj2cam[v, :3, 3]
            z = pc[:, 2]
            front = z > 1e-6
            zs = np.where(front, z, 1.0)
            u = np.floor(self.fx * pc[:, 0] / zs + self.cx)
            r = np.floor(self.fy * pc[:, 1] / zs + self.cy)
            in_img = front & (u >= 0) & (u < w) & (r >= 0) & (r < h)
            d = np.full(len(todo), np.nan)
            d[in_img] = self.depth[v, r[in_img].astype(np.int64), u[in_img].astype(np.int64)]
            hidden = np.isfinite(d) & (z > d + self.margin)  # NaN depth: no return -> free
            out[todo[~hidden]] = False
        return out.reshape(pts.shape[:-1])


def inside_reference(space: UnseenSpace, point: np.ndarray) -> bool:
    """Scalar reference of :meth:`UnseenSpace.inside` for one point (3,)."""
    _, h, w = space.depth.shape
    for v in range(space.n_views):
        x, y, z = space.obj2cam[v, :3, :3] @ np.asarray(point, float) + space.obj2cam[v, :3, 3]
        if z <= 1e-6:
            return False
        u = int(np.floor(space.fx * x / z + space.cx))
        r = int(np.floor(space.fy * y / z + space.cy))
        if not (0 <= u < w and 0 <= r < h):
            return False
        d = space.depth[v, r, u]
        if not np.isfinite(d) or z <= d + space.margin:
            return False
    return True


def link_points(hand, links, spacing: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Points on the collision shapes of ``links`` (link indices): ``(points (m, 3) in their
    link's frame, link (m,) int64)``, about ``spacing`` m apart."""
    from fgs.hand.shapes import _primitive_surface

    pts, owner = [], []
    for li in links:
        for shape in hand.links[li].shapes:
            p = _primitive_surface(shape, spacing)
            pts.append(p)
            owner.append(np.full(len(p), li, np.int64))
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    return np.concatenate(pts), np.concatenate(owner)


__all__ = ["UnseenSpace", "inside_reference", "link_points"]
