"""The object's cloud for extraction: a mesh is sampled, a cloud without normals gets them.

``normals_source`` records where the cloud's normals came from:

* ``mesh``                  — Poisson-disk samples of a mesh, normals of the sampled faces
  (winding flipped if the mesh is inside out);
* ``file``                  — a cloud file with normals (taken as outward);
* ``estimated-viewpoint``   — k-NN PCA normals oriented towards a known sensor viewpoint;
* ``estimated-consistent``  — k-NN PCA normals, consistent orientation + outward vote
  (see :mod:`fgs.geometry.normals`).
"""

from __future__ import annotations

import logging

import numpy as np

from fgs.errors import InputError
from fgs.extract.config import ExtractConfig
from fgs.geometry.normals import estimate_oriented_normals
from fgs.geometry.sampling import (
    PACKING_DENSITY,
    face_normals_areas,
    min_distance_for,
    sample_surface_poisson,
)
from fgs.objects.load import ObjectGeometry

log = logging.getLogger(__name__)


def mesh_spacing(smallest_radius: float, cfg: ExtractConfig) -> float:
    """Poisson-disk spacing (m) giving ``cfg.sample_points_per_disc`` points per smallest disc."""
    return min_distance_for(cfg.sample_points_per_disc, smallest_radius)


def object_cloud(
    geometry: ObjectGeometry,
    smallest_radius: float,
    cfg: ExtractConfig,
    rng: np.random.Generator,
    viewpoint: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, str]:
    """``(points (n,3) m, normals (n,3) unit outward, normals_source)`` of an object.

    smallest_radius : m, the smallest fingertip radius the cloud must serve (its density is
    set so that every disc of that radius holds ~``cfg.sample_points_per_disc`` points, the
    same cloud then serving every fingertip size).
    """
    if geometry.is_mesh:
        spacing = mesh_spacing(smallest_radius, cfg)
        _, areas = face_normals_areas(geometry.vertices, geometry.faces)
        expected = PACKING_DENSITY * float(areas.sum()) / spacing**2
        if expected > cfg.max_cloud_points:
            raise InputError(
                f"sampling the mesh ({areas.sum():.4g} m² of surface) at {spacing * 1e3:.3g} mm "
                f"would give ~{expected:.3g} points, more than extract.max_cloud_points = "
                f"{cfg.max_cloud_points} (is the object in mm? set its scale)"
            )
        if not areas.sum() > 0:
            raise InputError("the mesh has no surface area (all faces degenerate)")
        points, normals = sample_surface_poisson(geometry.vertices, geometry.faces, spacing, rng,
                                                 max_points=cfg.max_cloud_points)
        log.info("sampled %d points at %.3g mm spacing", len(points), spacing * 1e3)
        return points, normals, "mesh"
    points = geometry.points
    if geometry.normals is not None:
        return points, geometry.normals, "file"
    if len(points) < cfg.normals_k:
        raise InputError(
            f"the cloud has {len(points)} points and no normals; estimating normals needs at "
            f"least extract.normals_k = {cfg.normals_k} points"
        )
    normals, source = estimate_oriented_normals(points, cfg.normals_k, viewpoint)
    log.info("estimated normals for %d points (%s)", len(points), source)
    return points, normals, source



def smooth_depth(depth: np.ndarray, radius: int, tol: float) -> np.ndarray:
    """``(h, w)`` m: each valid pixel of ``depth`` (NaN = no return) replaced by the mean of the
    valid pixels within ``radius`` pixels (a square) whose depth lies within ``tol`` m of its
    own, so a depth step (a silhouette, a self-occlusion) is not blurred; ``radius`` 0: a copy.
    Why: a 16-bit PNG holds whole millimetres, and k-NN normals and the planarity test of Eq. 2
    on those steps lose the silhouette's units (docs/eval.md, "The same view as a 16-bit depth
    PNG")."""
    d = np.asarray(depth, dtype=float)
    if radius <= 0:
        return d.copy()
    h, w = d.shape
    pad = np.pad(d, radius, constant_values=np.nan)
    total, count = np.zeros_like(d), np.zeros_like(d)
    for dy in range(-radius, radius + 1):  # a stencil of (2 radius + 1)^2 shifted images
        for dx in range(-radius, radius + 1):
            nb = pad[radius + dy:radius + dy + h, radius + dx:radius + dx + w]
            with np.errstate(invalid="ignore"):
                ok = np.isfinite(nb) & (np.abs(nb - d) <= tol)
            total += np.where(ok, nb, 0.0)
            count += ok
    return np.where(np.isfinite(d), total / np.maximum(count, 1), np.nan)


def smooth_depth_reference(depth: np.ndarray, radius: int, tol: float) -> np.ndarray:
    """Scalar reference of :func:`smooth_depth`, pixel by pixel."""
    d = np.asarray(depth, dtype=float)
    out = np.full(d.shape, np.nan)
    h, w = d.shape
    for y in range(h):
        for x in range(w):
            if not np.isfinite(d[y, x]):
                continue
            vals = [d[j, i] for j in range(max(0, y - radius), min(h, y + radius + 1))
                    for i in range(max(0, x - radius), min(w, x + radius + 1))
                    if np.isfinite(d[j, i]) and abs(d[j, i] - d[y, x]) <= tol]
            out[y, x] = sum(vals) / len(vals)
    return out


def depth_cloud(depth: np.ndarray, intr, cam2obj: np.ndarray | None, cfg: ExtractConfig
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points (n,3) m, normals (n,3) unit towards the camera, scan_border (n,) bool)``.

    depth : (h, w) m, NaN = no return (:func:`fgs.sensor.depth.read_depth`); intr :
    :class:`fgs.sensor.camera.Intrinsics` of the same size; cam2obj : (4, 4) or None (the
    camera frame is then the object frame). The depth is first smoothed within steps
    (:func:`smooth_depth`, ``cfg.depth_smooth`` px, ``cfg.depth_smooth_tol`` m); the depth
    jumps of the scan borders are the raw image's. Normals are k-NN PCA (``cfg.normals_k``)
    turned towards the camera; the scan borders follow :mod:`fgs.extract.borders`.
    """
    from fgs.extract.borders import scan_border
    from fgs.sensor.depth import back_project, depth_jumps
    from fgs.sensor.normals import orient_towards, pca_normals

    h, w = depth.shape
    if (w, h) != (intr.width, intr.height):
        raise InputError(f"the depth image is {w}x{h} pixels but the intrinsics say "
                         f"{intr.width}x{intr.height}")
    smooth = smooth_depth(depth, cfg.depth_smooth, cfg.depth_smooth_tol)
    points, pixel = back_project(smooth, intr, cam2obj)
    if len(points) < cfg.normals_k:
        raise InputError(f"the depth image has {len(points)} valid pixels; estimating normals "
                         f"needs at least extract.normals_k = {cfg.normals_k}")
    eye = (np.eye(4) if cam2obj is None else np.asarray(cam2obj, float))[:3, 3]
    normals = orient_towards(pca_normals(points, cfg.normals_k), points, eye)
    border = scan_border(points, normals, eye, depth_jumps(depth).ravel()[pixel], cfg)
    log.info("depth image %dx%d: %d points, %d on scan borders", w, h, len(points),
             int(border.sum()))
    return points, normals, border
