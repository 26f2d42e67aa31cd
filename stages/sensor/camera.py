"""The pinhole camera of the virtual depth sensor: intrinsics, camera poses, pixel rays.

Camera frame (OpenCV convention): x right, y down, z along the optical axis (forward). A pose is
``cam2obj`` (4, 4): it maps camera-frame coordinates to the object frame, so its translation is
the camera centre and its third rotation column the viewing direction, both in the object frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.sensor.config import SensorConfig

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics: square pixels, principal point at the image centre.

    width, height : pixels; fx, fy : focal lengths in pixels; cx, cy : principal point, pixels.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_config(cls, cfg: SensorConfig) -> Intrinsics:
        f = (cfg.width / 2.0) / np.tan(np.radians(cfg.fov_deg) / 2.0)
        return cls(cfg.width, cfg.height, float(f), float(f), cfg.width / 2.0, cfg.height / 2.0)

    def as_array(self) -> np.ndarray:
        """(6,) float64: width, height, fx, fy, cx, cy."""
        return np.array([self.width, self.height, self.fx, self.fy, self.cx, self.cy], float)

    @classmethod
    def from_array(cls, a: np.ndarray) -> Intrinsics:
        return cls(int(a[0]), int(a[1]), float(a[2]), float(a[3]), float(a[4]), float(a[5]))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """cam2obj (4, 4) of a camera at ``eye`` (3,) m looking at ``target`` (3,) m, image y down.

    ``up`` (3,) is the object-frame direction that appears upwards in the image; it must not be
    parallel to the viewing direction.
    """
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("look_at: up is parallel to the viewing direction")
    x /= nx
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def _frame(up_axis: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, a, b): the up axis and two axes spanning the horizontal plane (right-handed)."""
    i = _AXES[up_axis]
    up = np.eye(3)[i]
    a = np.eye(3)[(i + 1) % 3]
    b = np.eye(3)[(i + 2) % 3]
    return up, a, b


def orbit_pose(centre: np.ndarray, cfg: SensorConfig, azimuth_deg: float,
               elevation_deg: float) -> np.ndarray:
    """cam2obj (4, 4) of a camera at ``cfg.distance`` from ``centre`` (3,) m, looking at it."""
    up, a, b = _frame(cfg.up_axis)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.cos(el) * (np.cos(az) * a + np.sin(az) * b) + np.sin(el) * up
    centre = np.asarray(centre, float)
    return look_at(centre + cfg.distance * direction, centre, up)


def full_scan_poses(centre: np.ndarray, cfg: SensorConfig) -> np.ndarray:
    """(v, 4, 4) cam2obj of the ``cfg.views`` views of a multi-view scan.

    Azimuths 360°·i/v; elevations alternate +e, −e (a single view uses +e) so that the object's
    top and bottom are both observed.
    """
    v = cfg.views
    poses = [
        orbit_pose(centre, cfg, 360.0 * i / v, cfg.elevation_deg * (1 if i % 2 == 0 else -1))
        for i in range(v)
    ]
    return np.stack(poses)


def partial_scan_poses(centre: np.ndarray, cfg: SensorConfig, views: int = 1,
                       of: int = 1) -> np.ndarray:
    """(views, 4, 4) cam2obj of a partial scan: the first ``views`` of ``of`` viewpoints.

    Viewpoint i sits at azimuth ``partial_azimuth_deg`` + 360°·i/``of`` and ``+elevation_deg``:
    the robot moves round the object, each new view as far as possible from the ones it has.
    """
    return np.stack([orbit_pose(centre, cfg, partial_azimuths(cfg, views, of)[i],
                                cfg.elevation_deg) for i in range(views)])


def partial_azimuths(cfg: SensorConfig, views: int = 1, of: int = 1) -> list[float]:
    """Azimuths (degrees) of the first ``views`` of ``of`` partial viewpoints."""
    if not 1 <= views <= max(of, 1):
        raise ValueError(f"partial scan: {views} views of {of}")
    return [(cfg.partial_azimuth_deg + 360.0 * i / of) % 360.0 for i in range(views)]


def pixel_window(intr: Intrinsics, cam2obj: np.ndarray, vertices: np.ndarray,
                 pad: int = 2) -> tuple[int, int, int, int]:
    """(u0, u1, v0, v1): the pixel box that holds the projection of ``vertices`` (v, 3) m.

    Only these pixels can see the object, so only their rays are cast. The full image when a
    vertex lies behind the camera (its projection is then unbounded).
    """
    obj2cam = np.linalg.inv(cam2obj)
    pc = vertices @ obj2cam[:3, :3].T + obj2cam[:3, 3]
    if (pc[:, 2] <= 1e-6).any():
        return 0, intr.width, 0, intr.height
    u = intr.fx * pc[:, 0] / pc[:, 2] + intr.cx
    v = intr.fy * pc[:, 1] / pc[:, 2] + intr.cy
    u0 = int(np.clip(np.floor(u.min()) - pad, 0, intr.width))
    u1 = int(np.clip(np.ceil(u.max()) + pad, 0, intr.width))
    v0 = int(np.clip(np.floor(v.min()) - pad, 0, intr.height))
    v1 = int(np.clip(np.ceil(v.max()) + pad, 0, intr.height))
    return u0, u1, v0, v1


def pixel_rays(intr: Intrinsics, cam2obj: np.ndarray,
               window: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rays through pixel centres: origin (3,) m and unit directions (n, 3), object frame.

    ``window`` = (u0, u1, v0, v1) restricts the pixels (row-major over v, then u).
    """
    u0, u1, v0, v1 = window or (0, intr.width, 0, intr.height)
    u, v = np.meshgrid(np.arange(u0, u1) + 0.5, np.arange(v0, v1) + 0.5)
    d = np.stack([(u.ravel() - intr.cx) / intr.fx, (v.ravel() - intr.cy) / intr.fy,
                  np.ones(u.size)], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return cam2obj[:3, 3].copy(), d @ cam2obj[:3, :3].T
