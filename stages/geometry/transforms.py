"""Rigid transforms, quaternions (wxyz) and the rigid fit of point + normal sets.

Conventions (docs/CONVENTIONS.md §0): transforms are 4x4 float64 named ``a2b`` (maps coordinates in frame a
to frame b); quaternions are ``(w, x, y, z)`` inside fgs, pybullet's ``(x, y, z, w)`` only at
the pybullet boundary (see :func:`quat_wxyz_to_xyzw`).
"""

from __future__ import annotations

import numpy as np


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(..., 4, 4) from rotation (..., 3, 3) and translation (..., 3)."""
    rotation = np.asarray(rotation, dtype=float)
    translation = np.asarray(translation, dtype=float)
    shape = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def invert(a2b: np.ndarray) -> np.ndarray:
    """b2a for a rigid (..., 4, 4) a2b."""
    r = np.swapaxes(a2b[..., :3, :3], -1, -2)
    t = -np.einsum("...ij,...j->...i", r, a2b[..., :3, 3])
    return make_transform(r, t)


def apply(a2b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (..., n, 3) in frame a -> frame b."""
    return points @ np.swapaxes(a2b[..., :3, :3], -1, -2) + a2b[..., None, :3, 3]


def rotate(a2b: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Directions (..., n, 3) in frame a -> frame b (no translation)."""
    return vectors @ np.swapaxes(a2b[..., :3, :3], -1, -2)


def rot_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about unit ``axis`` (3,) or (..., 3) by ``angle`` (...) rad."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    x, y, z = np.moveaxis(np.broadcast_to(axis, angle.shape + (3,)), -1, 0)
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    return np.stack(
        [
            np.stack([c + x * x * C, x * y * C - z * s, x * z * C + y * s], -1),
            np.stack([y * x * C + z * s, c + y * y * C, y * z * C - x * s], -1),
            np.stack([z * x * C - y * s, z * y * C + x * s, c + z * z * C], -1),
        ],
        -2,
    )


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return (
        rot_axis_angle(np.array([0.0, 0, 1]), np.asarray(yaw))
        @ rot_axis_angle(np.array([0.0, 1, 0]), np.asarray(pitch))
        @ rot_axis_angle(np.array([1.0, 0, 0]), np.asarray(roll))
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) wxyz with w >= 0."""
    r = np.asarray(r, dtype=float)
    m = r.reshape(-1, 3, 3)
    q = np.empty((m.shape[0], 4))
    tr = np.trace(m, axis1=1, axis2=2)
    # Shepperd's method: pick the largest of (w, x, y, z) to divide by, for stability.
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], 1)
    k = np.argmax(cand, 1)
    for i in range(4):
        sel = k == i
        if not sel.any():
            continue
        a = m[sel]
        if i == 0:
            s = np.sqrt(1.0 + tr[sel]) * 2
            q[sel] = np.stack([0.25 * s, (a[:, 2, 1] - a[:, 1, 2]) / s,
                               (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s], 1)
        elif i == 1:
            s = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, 0.25 * s,
                               (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s], 1)
        elif i == 2:
            s = np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 0, 1] + a[:, 1, 0]) / s,
                               0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s], 1)
        else:
            s = np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1]) * 2
            q[sel] = np.stack([(a[:, 1, 0] - a[:, 0, 1]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                               (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s], 1)
    q[q[:, 0] < 0] *= -1
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(r.shape[:-2] + (4,))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) wxyz -> rotation matrices (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """fgs (w, x, y, z) -> pybullet (x, y, z, w)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], -1)


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """pybullet (x, y, z, w) -> fgs (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], -1)


def fit_rigid(
    src_points: np.ndarray,
    dst_points: np.ndarray,
    src_normals: np.ndarray | None = None,
    dst_normals: np.ndarray | None = None,
    normal_weight: float = 0.05,
) -> np.ndarray:
    """Least-squares rigid transform src2dst mapping points (and normals) onto each other.

    Batched Kabsch: ``src_points, dst_points : (..., n, 3)``; normals, if given, ``(..., n, 3)``
    unit vectors that enter the rotation fit as extra point pairs scaled by ``normal_weight``
    (m), so a few millimetres of position matter as much as a few degrees of normal.
    Returns ``(..., 4, 4)``. Reflections are excluded (det = +1).
    """
    src = np.asarray(src_points, dtype=float)
    dst = np.asarray(dst_points, dtype=float)
    cs = src.mean(-2, keepdims=True)
    cd = dst.mean(-2, keepdims=True)
    a = src - cs
    b = dst - cd
    if src_normals is not None and dst_normals is not None:
        a = np.concatenate([a, normal_weight * np.asarray(src_normals, dtype=float)], -2)
        b = np.concatenate([b, normal_weight * np.asarray(dst_normals, dtype=float)], -2)
    h = np.swapaxes(a, -1, -2) @ b
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    diag = np.ones(h.shape[:-2] + (3,))
    diag[..., 2] = d
    r = np.swapaxes(vt, -1, -2) @ (diag[..., :, None] * np.swapaxes(u, -1, -2))
    t = cd[..., 0, :] - np.einsum("...ij,...j->...i", r, cs[..., 0, :])
    return make_transform(r, t)


def random_rotation(rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Uniformly random rotation matrices (size, 3, 3) (or (3, 3) when size is None)."""
    q = rng.normal(size=(1 if size is None else size, 4))
    r = quat_to_matrix(q)
    return r[0] if size is None else r
