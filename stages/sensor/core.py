"""The virtual depth sensor: ray-cast a triangle mesh from pinhole views, add noise, estimate normals.

For each view, rays through the pixel centres that can see the object are cast against the mesh
(open3d ``RaycastingScene``). A ray that hits the surface more obliquely than
``max_incidence_deg`` returns nothing, as on a real structured-light or time-of-flight sensor.
The measured range is the true range plus Gaussian noise N(0, σ²) along the viewing ray. Normals
are estimated from each view's noisy points (k-NN PCA) and turned towards that view's camera,
which makes them outward. Everything is in the object frame, metres.

Pure numpy apart from the ray casting; the generator is injected.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from fgs.errors import InputError, NoResultError
from fgs.sensor.camera import (
    Intrinsics,
    full_scan_poses,
    partial_scan_poses,
    pixel_rays,
    pixel_window,
)
from fgs.sensor.config import SensorConfig
from fgs.sensor.normals import view_normals

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Scan:
    """A (multi-view) depth scan of a mesh.

    points         : (n, 3) float64, m, object frame — measured (noisy) points
    normals        : (n, 3) float64 unit, outward (towards the camera that saw the point)
    view           : (n,) int32 — index into ``cam2obj`` of the view that saw the point
    surface_points : (n, 3) float64, m — the noise-free hit on the mesh of the same ray
    triangles      : (n,) int64 — the mesh triangle the ray hit
    cam2obj        : (v, 4, 4) float64 — camera poses (OpenCV camera frame, see camera.py)
    intrinsics     : the pinhole intrinsics shared by every view
    noise_sigma    : float, m — σ of the noise along each ray
    rays_cast      : int — rays cast over all views (hits and misses)
    """

    points: np.ndarray
    normals: np.ndarray
    view: np.ndarray
    surface_points: np.ndarray
    triangles: np.ndarray
    cam2obj: np.ndarray
    intrinsics: Intrinsics
    noise_sigma: float
    rays_cast: int

    @property
    def n_views(self) -> int:
        return len(self.cam2obj)

    def cloud(self) -> np.ndarray:
        """(n, 6) float64: x y z nx ny nz — the ``.npy`` cloud ``fgs extract`` reads."""
        return np.hstack([self.points, self.normals])


def _raycaster(vertices: np.ndarray, faces: np.ndarray):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)),
    )

    def cast(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rays = np.empty((len(dirs), 6), np.float32)
        rays[:, :3], rays[:, 3:] = origin, dirs
        out = scene.cast_rays(o3d.core.Tensor(rays))
        return out["t_hit"].numpy().astype(np.float64), out["primitive_ids"].numpy()

    return cast


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


def mesh_centre(vertices: np.ndarray) -> np.ndarray:
    """(3,) m: the centre of the mesh's axis-aligned bounding box (what the cameras look at)."""
    return 0.5 * (vertices.min(0) + vertices.max(0))


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> None:
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError(f"sensor: vertices have shape {vertices.shape}, expected (v, 3) with v > 0")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(f"sensor: faces have shape {faces.shape}, expected (f, 3) with f > 0 "
                         "(the sensor needs a triangle mesh, not a cloud)")
    if not np.isfinite(vertices).all():
        raise InputError("sensor: mesh vertices contain NaN or infinite values")


def scan(vertices: np.ndarray, faces: np.ndarray, cfg: SensorConfig, rng: np.random.Generator,
         views: np.ndarray | None = None) -> Scan:
    """Scan a mesh from ``views`` (v, 4, 4) cam2obj (default: the full multi-view circle).

    vertices : (v, 3) float64, m, object frame; faces : (f, 3) int64.
    Raises :class:`NoResultError` when no view sees the object.
    """
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces, np.int64)
    _check_mesh(vertices, faces)
    if views is None:
        views = full_scan_poses(mesh_centre(vertices), cfg)
    views = np.asarray(views, float).reshape(-1, 4, 4)
    intr = Intrinsics.from_config(cfg)
    cast = _raycaster(vertices, faces)
    fnormals = _face_normals(vertices, faces)
    cos_min = np.cos(np.radians(cfg.max_incidence_deg))
    parts: list[tuple[np.ndarray, ...]] = []
    rays_cast = 0
    for v, pose in enumerate(views):
        origin, dirs = pixel_rays(intr, pose, pixel_window(intr, pose, vertices))
        rays_cast += len(dirs)
        t, tri = cast(origin, dirs)
        hit = np.isfinite(t)
        t, tri, dirs = t[hit], tri[hit].astype(np.int64), dirs[hit]
        grazing = np.abs(np.einsum("ij,ij->i", fnormals[tri], dirs)) < cos_min
        t, tri, dirs = t[~grazing], tri[~grazing], dirs[~grazing]
        noisy = t + rng.normal(0.0, cfg.noise_sigma, len(t)) if cfg.noise_sigma > 0 else t
        parts.append((origin + noisy[:, None] * dirs, origin + t[:, None] * dirs, tri,
                      np.full(len(t), v, np.int32)))
        log.debug("view %d: %d rays, %d returns", v, len(hit), len(t))
    points = np.concatenate([p[0] for p in parts])
    if len(points) == 0:
        raise NoResultError(f"sensor: none of the {len(views)} views sees the object "
                            f"(camera distance {cfg.distance} m, fov {cfg.fov_deg} deg)")
    surface = np.concatenate([p[1] for p in parts])
    tris = np.concatenate([p[2] for p in parts])
    view = np.concatenate([p[3] for p in parts])
    normals = view_normals(points, view, views[:, :3, 3], cfg.normals_k)
    ok = np.isfinite(normals).all(1)  # views with < 3 returns cannot give normals
    log.info("scan: %d views, %d rays, %d points", len(views), rays_cast, int(ok.sum()))
    return Scan(points[ok], normals[ok], view[ok], surface[ok], tris[ok], views, intr,
                float(cfg.noise_sigma), rays_cast)


def full_scan(vertices: np.ndarray, faces: np.ndarray, cfg: SensorConfig,
              rng: np.random.Generator) -> Scan:
    """The multi-view (noisy, complete) scan: ``cfg.views`` views around the object."""
    return scan(vertices, faces, cfg, rng, full_scan_poses(mesh_centre(vertices), cfg))


def partial_scan(vertices: np.ndarray, faces: np.ndarray, cfg: SensorConfig,
                 rng: np.random.Generator) -> Scan:
    """The single-view (partial) scan from ``cfg.partial_azimuth_deg``."""
    return scan(vertices, faces, cfg, rng, partial_scan_poses(mesh_centre(vertices), cfg))
