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
from dataclasses import dataclass, field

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
from fgs.sensor.depth import depth_jumps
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
    depth_jump     : (n,) float64, m — how much nearer an image neighbour (2 px) of the point's
                     pixel is (:func:`fgs.sensor.depth.depth_jumps`; 0 if none is nearer)
    pixel          : (n,) int64 — the point's pixel in its view's image, v · width + u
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
    depth_jump: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pixel: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def n_views(self) -> int:
        return len(self.cam2obj)

    def eyes(self) -> np.ndarray:
        """(n, 3) m: the centre of the camera that saw each point."""
        return self.cam2obj[self.view, :3, 3]

    def depth_image(self, v: int = 0) -> np.ndarray:
        """(height, width) m: view ``v``'s measured depth (z along the optical axis), NaN = none."""
        sel = self.view == v
        obj2cam = np.linalg.inv(self.cam2obj[v])
        z = self.points[sel] @ obj2cam[2, :3] + obj2cam[2, 3]
        img = np.full(self.intrinsics.height * self.intrinsics.width, np.nan)
        img[self.pixel[sel]] = z
        return img.reshape(self.intrinsics.height, self.intrinsics.width)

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
        u0, u1, v0, v1 = window = pixel_window(intr, pose, vertices)
        origin, dirs_all = pixel_rays(intr, pose, window)
        rays_cast += len(dirs_all)
        t, tri = cast(origin, dirs_all)
        keep = np.flatnonzero(np.isfinite(t))
        t, tri, dirs = t[keep], tri[keep].astype(np.int64), dirs_all[keep]
        grazing = np.abs(np.einsum("ij,ij->i", fnormals[tri], dirs)) < cos_min
        keep, t, tri, dirs = keep[~grazing], t[~grazing], tri[~grazing], dirs[~grazing]
        noisy = t + rng.normal(0.0, cfg.noise_sigma, len(t)) if cfg.noise_sigma > 0 else t
        # The window's depth image (z along the optical axis) for the depth discontinuities.
        img = np.full((v1 - v0) * (u1 - u0), np.nan)
        img[keep] = noisy * (dirs @ pose[:3, 2])
        jump = depth_jumps(img.reshape(v1 - v0, u1 - u0)).ravel()[keep]
        pixel = (keep // (u1 - u0) + v0) * intr.width + keep % (u1 - u0) + u0
        parts.append((origin + noisy[:, None] * dirs, origin + t[:, None] * dirs, tri,
                      np.full(len(t), v, np.int32), jump, pixel))
        log.debug("view %d: %d rays, %d returns", v, len(dirs_all), len(t))
    points = np.concatenate([p[0] for p in parts])
    if len(points) == 0:
        raise NoResultError(f"sensor: none of the {len(views)} views sees the object "
                            f"(camera distance {cfg.distance} m, fov {cfg.fov_deg} deg)")
    surface = np.concatenate([p[1] for p in parts])
    tris = np.concatenate([p[2] for p in parts])
    view = np.concatenate([p[3] for p in parts])
    jumps = np.concatenate([p[4] for p in parts])
    pixels = np.concatenate([p[5] for p in parts]).astype(np.int64)
    normals = view_normals(points, view, views[:, :3, 3], cfg.normals_k)
    ok = np.isfinite(normals).all(1)  # views with < 3 returns cannot give normals
    log.info("scan: %d views, %d rays, %d points", len(views), rays_cast, int(ok.sum()))
    return Scan(points[ok], normals[ok], view[ok], surface[ok], tris[ok], views, intr,
                float(cfg.noise_sigma), rays_cast, jumps[ok], pixels[ok])


def full_scan(vertices: np.ndarray, faces: np.ndarray, cfg: SensorConfig,
              rng: np.random.Generator) -> Scan:
    """The multi-view (noisy, complete) scan: ``cfg.views`` views around the object."""
    return scan(vertices, faces, cfg, rng, full_scan_poses(mesh_centre(vertices), cfg))


def partial_scan(vertices: np.ndarray, faces: np.ndarray, cfg: SensorConfig,
                 rng: np.random.Generator, views: int = 1, of: int = 1) -> Scan:
    """The partial scan from ``cfg.partial_azimuth_deg`` (one view), or its first ``views``
    of ``of`` viewpoints (:func:`fgs.sensor.camera.partial_scan_poses`). The first view's
    points do not change when views are added (its noise is drawn first)."""
    return scan(vertices, faces, cfg, rng,
                partial_scan_poses(mesh_centre(vertices), cfg, views, of))
