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


def rigid_correlation(
    src_points: np.ndarray,
    dst_points: np.ndarray,
    src_normals: np.ndarray | None = None,
    dst_normals: np.ndarray | None = None,
    normal_weight: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The least-squares rigid fit's data (:func:`fit_rigid`): ``h (..., 3, 3)``, the correlation
    ``Σ a bᵀ`` of the centred source and destination points (and the normals, as point pairs
    scaled by ``normal_weight`` m), and the centroids ``cs, cd (..., 1, 3)``."""
    src = np.asarray(src_points, dtype=float)
    dst = np.asarray(dst_points, dtype=float)
    cs = src.mean(-2, keepdims=True)
    cd = dst.mean(-2, keepdims=True)
    a = src - cs
    b = dst - cd
    if src_normals is not None and dst_normals is not None:
        a = np.concatenate([a, normal_weight * np.asarray(src_normals, dtype=float)], -2)
        b = np.concatenate([b, normal_weight * np.asarray(dst_normals, dtype=float)], -2)
    return np.swapaxes(a, -1, -2) @ b, cs, cd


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
    h, cs, cd = rigid_correlation(src_points, dst_points, src_normals, dst_normals,
                                  normal_weight)
    r = _kabsch_rotation(h)
    t = cd[..., 0, :] - np.einsum("...ij,...j->...i", r, cs[..., 0, :])
    return make_transform(r, t)


def _kabsch_rotation(h: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` the proper rotations maximising ``Σ bᵢ · R aᵢ`` for correlations
    ``h = Σ aᵢ bᵢᵀ (..., 3, 3)``, by SVD (the reflection excluded: det = +1)."""
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    diag = np.ones(h.shape[:-2] + (3,))
    diag[..., 2] = d
    return np.swapaxes(vt, -1, -2) @ (diag[..., :, None] * np.swapaxes(u, -1, -2))


def _det3(a, b, c, d, e, f, g, h, i):
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def horn_terms(sxx, sxy, sxz, syx, syy, syz, szx, szy, szz):
    """Horn's traceless symmetric 4 x 4 matrix N of a correlation ``h`` (its entries row by
    row) as ``(n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, c1, c0)``: its upper triangle
    and the lower coefficients of its characteristic polynomial λ⁴ + c₂λ² + c₁λ + c₀. Plain
    arithmetic, elementwise: numpy arrays here, scalars in the deep-seed flag's compiled loop
    (:mod:`fgs.plan.seed_flag_kernel` compiles this very function)."""
    n00, n11 = sxx + syy + szz, sxx - syy - szz
    n22, n33 = -sxx + syy - szz, -sxx - syy + szz
    n01, n02, n03 = syz - szy, szx - sxz, sxy - syx
    n12, n13, n23 = sxy + syx, szx + sxz, syz + szy
    # -8 det h, written out (a callee would not compile with it)
    c1 = -8.0 * (sxx * (syy * szz - syz * szy) - sxy * (syx * szz - syz * szx)
                 + sxz * (syx * szy - syy * szx))
    # det N by the 2 x 2 minors of rows 0-1 and of rows 2-3 (Laplace)
    a01, a02, a03 = n00 * n11 - n01 * n01, n00 * n12 - n02 * n01, n00 * n13 - n03 * n01
    a12, a13, a23 = n01 * n12 - n02 * n11, n01 * n13 - n03 * n11, n02 * n13 - n03 * n12
    b01, b02, b03 = n02 * n13 - n12 * n03, n02 * n23 - n22 * n03, n02 * n33 - n23 * n03
    b12, b13, b23 = n12 * n23 - n22 * n13, n12 * n33 - n23 * n13, n22 * n33 - n23 * n23
    c0 = a01 * b23 - a02 * b13 + a03 * b12 + a12 * b03 - a13 * b02 + a23 * b01
    return n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, c1, c0


def best_rotation_quaternions(h: np.ndarray, iterations: int = 30) -> np.ndarray:
    """``(..., 4)`` unit quaternions (w, x, y, z) of the proper rotations R that maximise
    ``Σ bᵢ · R aᵢ`` for correlations ``h = Σ aᵢ bᵢᵀ (..., 3, 3)``: the rotation of
    :func:`fit_rigid` (the same to ~10⁻¹³ where the optimum is unique), for a fraction of a
    batched 3 x 3 SVD's cost.

    Horn's quaternion form: R is the eigenvector of the largest eigenvalue of a traceless
    symmetric 4 x 4 matrix N of ``h``, found as Theobald's QCP does — Newton on N's
    characteristic polynomial λ⁴ + c₂λ² + c₁λ + c₀, from an upper bound of its largest root
    (so it descends to that root), then a column of the adjugate of N − λI (rank 3: every
    column is a multiple of the eigenvector; the one with the largest diagonal entry is the
    best conditioned). Every quantity is an entry-major ``(N,)`` array: elementwise numpy,
    no per-matrix LAPACK calls. Where the largest eigenvalue is (nearly) repeated and the
    rotation (nearly) not unique, the row is solved by SVD as :func:`fit_rigid` solves it."""
    h = np.asarray(h, dtype=float)
    shape = h.shape[:-2]
    s = np.moveaxis(h.reshape(-1, 9), -1, 0)  # (9, N): entry-major
    n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, c1, c0 = horn_terms(*s)
    c2 = -2.0 * (s * s).sum(0)  # -tr(N²) / 2
    # sqrt(tr N²) bounds every eigenvalue; from above the largest root, Newton on a polynomial
    # with real roots descends to it monotonically
    lam = np.sqrt(-2.0 * c2)
    for _ in range(iterations):
        l2 = lam * lam
        f = (l2 + c2) * l2 + c1 * lam + c0
        df = (4.0 * l2 + 2.0 * c2) * lam + c1
        step = f / np.where(df == 0.0, 1.0, df)
        lam = lam - step
        if np.all(np.abs(step) <= 1e-13 * np.abs(lam)):
            break
    m = [[n00 - lam, n01, n02, n03], [n01, n11 - lam, n12, n13],
         [n02, n12, n22 - lam, n23], [n03, n13, n23, n33 - lam]]
    rest = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    adj = np.empty((4, 4, len(lam)))  # symmetric, as N − λI
    for i in range(4):
        for j in range(i, 4):
            minor = _det3(*(m[r][c] for r in rest[i] for c in rest[j]))
            adj[i, j] = adj[j, i] = -minor if (i + j) % 2 else minor
    col = np.abs(adj[np.arange(4), np.arange(4)]).argmax(0)
    q = adj[:, col, np.arange(len(lam))]  # (4, N)
    norm = np.sqrt((q * q).sum(0))
    # A repeated largest eigenvalue (collinear points, no normals: the rotation about the line
    # is free) leaves the adjugate zero, and a nearly repeated one leaves it small and its
    # direction off by ε(λ/gap)², against the SVD's ε·λ/gap: such rows (adjugate below 10⁻³λ³,
    # i.e. a gap below ~10⁻³λ; none among the planner's pools, whose smallest is 0.017, on the
    # plane's first batch of 100 runs) take the SVD's answer, as fit_rigid's.
    weak = ~(norm > 1e-3 * np.maximum(lam, 1e-300) ** 3)
    q = q / np.where(weak, 1.0, norm)
    if weak.any():
        q[:, weak] = matrix_to_quat(_kabsch_rotation(h.reshape(-1, 3, 3)[weak])).T
    return np.moveaxis(q, 0, -1).reshape(shape + (4,))


def random_rotation(rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Uniformly random rotation matrices (size, 3, 3) (or (3, 3) when size is None)."""
    q = rng.normal(size=(1 if size is None else size, 4))
    r = quat_to_matrix(q)
    return r[0] if size is None else r
