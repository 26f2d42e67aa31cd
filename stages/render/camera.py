"""A pinhole camera for the grasp pictures (pure numpy, OpenGL conventions).

The view and projection matrices are built here and handed to the renderer as they are, so a
world point can be projected to its pixel without the renderer (the tests do that to check the
picture shows the hand where forward kinematics puts it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """view (4,4) world -> eye (OpenGL: the camera looks along -z); proj (4,4) eye -> clip;
    width, height px."""

    view: np.ndarray
    proj: np.ndarray
    width: int
    height: int

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pixels (n,2) float (column, row; row 0 at the top), depth (n,) in [0,1])`` of
        world ``points (n,3)`` m; depth is the depth-buffer value (OpenGL window z)."""
        p = np.asarray(points, float).reshape(-1, 3)
        clip = (self.proj @ self.view @ np.c_[p, np.ones(len(p))].T).T
        ndc = clip[:, :3] / clip[:, 3:4]
        col = (ndc[:, 0] + 1.0) / 2.0 * self.width
        row = (1.0 - ndc[:, 1]) / 2.0 * self.height
        return np.c_[col, row], (ndc[:, 2] + 1.0) / 2.0


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(4,4) OpenGL view matrix (gluLookAt)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:  # up parallel to the view direction: pick any perpendicular
        s = np.cross(f, np.eye(3)[np.argmin(np.abs(f))])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4,4) OpenGL perspective projection (gluPerspective), vertical field of view."""
    f = 1.0 / np.tan(np.deg2rad(fov_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def frame_grasp(points: np.ndarray, palm2obj: np.ndarray, *, width: int = 480, height: int = 360,
                fov_deg: float = 40.0) -> Camera:
    """A camera that sees all ``points (n,3)`` (object + hand, object frame), looking from the
    side of the palm (its x axis, tilted towards the approach and F3) so that the fingers and
    the object between them are all in view."""
    pts = np.asarray(points, float)
    centre = (pts.min(0) + pts.max(0)) / 2.0
    radius = float(np.linalg.norm(pts - centre, axis=1).max())
    r = np.asarray(palm2obj, float)[:3, :3]
    d = r @ np.array([1.0, 0.45, -0.35])
    d /= np.linalg.norm(d)
    half = np.deg2rad(fov_deg) / 2.0 * min(1.0, width / height)
    dist = 1.08 * radius / np.sin(half)
    eye = centre + dist * d
    return Camera(look_at(eye, centre, -r[:, 2]), perspective(fov_deg, width / height,
                                                            max(dist - 2 * radius, 1e-3) * 0.5,
                                                            dist + 2 * radius),
                  width, height)
