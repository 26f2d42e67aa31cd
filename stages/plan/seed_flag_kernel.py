"""The deep-seed flag's loop compiled (numba): :class:`fgs.plan.seed_flag.SeedFlag` calls
:func:`flag` once per batch of contact sets.

For each contact set and each of its k seeds (reach samples): the seed's pads are rigidly
aligned onto the contacts (the least-squares fit of :func:`fgs.geometry.transforms.fit_rigid`,
its rotation by Horn's quaternion as :func:`fgs.geometry.transforms.best_rotation_quaternions`
finds it, the SVD where the rotation is nearly not unique), then the core spheres of the
links are placed and looked up in the cloud's voxel distance grid. A seed is deep as soon as
one sphere is; a set is flagged only when every seed is, so both loops stop early. The numpy
reference, :meth:`fgs.plan.seed_flag.SeedFlag.reference`, computes the same by whole arrays; the
tests hold the two to the same flags.

Lengths m, object frame; the frames of the seeds' links are palm-frame ``(3, 4)`` rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fgs.geometry import transforms

#: the source points' weight of the normals in the rigid fit, m (fit_rigid's default)
NORMAL_WEIGHT = 0.05

_REST = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], np.int64)

# the numpy fit's own arithmetic, compiled for scalars
_horn = njit(cache=True)(transforms.horn_terms)
_det3 = njit(cache=True)(transforms._det3)


@njit(cache=True)
def _rotation(hm, r, rest):
    """Write into ``r (3, 3)`` the proper rotation maximising Σ bᵢ · R aᵢ for the correlation
    ``hm = Σ aᵢ bᵢᵀ``: Newton on the characteristic polynomial of Horn's matrix from above its
    largest root, then a column of the adjugate (Theobald's QCP, as
    best_rotation_quaternions). False where the adjugate is too small to trust (a nearly
    repeated eigenvalue): the caller solves by SVD."""
    n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, c1, c0 = _horn(
        hm[0, 0], hm[0, 1], hm[0, 2], hm[1, 0], hm[1, 1], hm[1, 2], hm[2, 0], hm[2, 1], hm[2, 2])
    c2 = 0.0
    for i in range(3):
        for j in range(3):
            c2 += hm[i, j] * hm[i, j]
    c2 = -2.0 * c2
    lam = np.sqrt(-2.0 * c2)
    for _ in range(30):
        l2 = lam * lam
        f = (l2 + c2) * l2 + c1 * lam + c0
        df = (4.0 * l2 + 2.0 * c2) * lam + c1
        step = f / (1.0 if df == 0.0 else df)
        lam -= step
        if abs(step) <= 1e-13 * abs(lam):
            break
    m = np.empty((4, 4))
    m[0, 0], m[0, 1], m[0, 2], m[0, 3] = n00 - lam, n01, n02, n03
    m[1, 1], m[1, 2], m[1, 3] = n11 - lam, n12, n13
    m[2, 2], m[2, 3], m[3, 3] = n22 - lam, n23, n33 - lam
    for i in range(4):
        for j in range(i):
            m[i, j] = m[j, i]
    # the adjugate's column with the largest diagonal entry (the best conditioned)
    best, col = -1.0, 0
    for i in range(4):
        a0, a1, a2 = rest[i, 0], rest[i, 1], rest[i, 2]
        minor = _det3(m[a0, a0], m[a0, a1], m[a0, a2], m[a1, a0], m[a1, a1], m[a1, a2],
                      m[a2, a0], m[a2, a1], m[a2, a2])
        if abs(minor) > best:
            best, col = abs(minor), i
    q = np.empty(4)
    k0, k1, k2 = rest[col, 0], rest[col, 1], rest[col, 2]
    norm = 0.0
    for i in range(4):
        a0, a1, a2 = rest[i, 0], rest[i, 1], rest[i, 2]
        minor = _det3(m[a0, k0], m[a0, k1], m[a0, k2], m[a1, k0], m[a1, k1], m[a1, k2],
                      m[a2, k0], m[a2, k1], m[a2, k2])
        q[i] = -minor if (i + col) % 2 else minor
        norm += q[i] * q[i]
    norm = np.sqrt(norm)
    if not norm > 1e-3 * max(lam, 1e-300) ** 3:
        return False
    w, x, y, z = q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    return True


@njit(cache=True)
def _svd_rotation(hm, r):
    u, _, vt = np.linalg.svd(hm)
    if np.linalg.det(vt.T @ u.T) < 0:
        for i in range(3):
            vt[2, i] = -vt[2, i]
    r[:, :] = vt.T @ u.T


@njit(cache=True)
def flag(near, contacts, normals_out, pad_c, pad_n, frames, slot, sph_link, sph_c, sph_r,
         dist, lo, h, dims, out):
    """``out[b]`` = every seed ``near[b]`` leaves a core sphere deep in the cloud.

    near (B, k) int64 reach samples; contacts, normals_out (B, 3, 3) (outward normals);
    pad_c, pad_n (S, 3, 3) the samples' pads (palm frame, normals out of the pads);
    frames (F, L, 3, 4) the links' palm-frame poses, row ``slot[s]`` for sample s;
    sph_link (P,) int64 into L, sph_c (P, 3) link frame, sph_r (P,) m;
    dist the grid's flat distances (m), lo (3,) its corner, h its edge, dims (3,) int64.
    A sphere (q, r) is deep when D + |q − c| < r for its voxel (centre c, distance D): an
    occupied voxel's centre lies inside it."""
    n_b, k = near.shape
    a = np.empty((6, 3))
    bb = np.empty((6, 3))
    hm = np.empty((3, 3))
    r = np.empty((3, 3))
    t = np.empty(3)
    cs = np.empty(3)
    cd = np.empty(3)
    rest = _REST
    for b in range(n_b):
        flagged = True
        for i in range(3):
            cd[i] = (contacts[b, 0, i] + contacts[b, 1, i] + contacts[b, 2, i]) / 3.0
        for j in range(k):
            s = near[b, j]
            for i in range(3):
                cs[i] = (pad_c[s, 0, i] + pad_c[s, 1, i] + pad_c[s, 2, i]) / 3.0
            for p in range(3):
                for i in range(3):
                    a[p, i] = pad_c[s, p, i] - cs[i]
                    bb[p, i] = contacts[b, p, i] - cd[i]
                    a[3 + p, i] = NORMAL_WEIGHT * pad_n[s, p, i]
                    bb[3 + p, i] = -NORMAL_WEIGHT * normals_out[b, p, i]
            for i in range(3):
                for jj in range(3):
                    acc = 0.0
                    for p in range(6):
                        acc += a[p, i] * bb[p, jj]
                    hm[i, jj] = acc
            if not _rotation(hm, r, rest):
                _svd_rotation(hm, r)
            for i in range(3):
                t[i] = cd[i] - (r[i, 0] * cs[0] + r[i, 1] * cs[1] + r[i, 2] * cs[2])
            row = slot[s]
            deep = False
            for p in range(len(sph_r)):
                f = frames[row, sph_link[p]]
                x, y, z = sph_c[p, 0], sph_c[p, 1], sph_c[p, 2]
                q0 = f[0, 0] * x + f[0, 1] * y + f[0, 2] * z + f[0, 3]
                q1 = f[1, 0] * x + f[1, 1] * y + f[1, 2] * z + f[1, 3]
                q2 = f[2, 0] * x + f[2, 1] * y + f[2, 2] * z + f[2, 3]
                u0 = (r[0, 0] * q0 + r[0, 1] * q1 + r[0, 2] * q2 + t[0] - lo[0]) / h
                u1 = (r[1, 0] * q0 + r[1, 1] * q1 + r[1, 2] * q2 + t[1] - lo[1]) / h
                u2 = (r[2, 0] * q0 + r[2, 1] * q1 + r[2, 2] * q2 + t[2] - lo[2]) / h
                i0, i1, i2 = np.floor(u0), np.floor(u1), np.floor(u2)
                if i0 < 0 or i0 >= dims[0] or i1 < 0 or i1 >= dims[1] or i2 < 0 or i2 >= dims[2]:
                    continue
                e0, e1, e2 = u0 - i0 - 0.5, u1 - i1 - 0.5, u2 - i2 - 0.5
                d = dist[(int(i0) * dims[1] + int(i1)) * dims[2] + int(i2)]
                if d + h * np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) < sph_r[p]:
                    deep = True
                    break
            if not deep:
                flagged = False
                break
        out[b] = flagged


__all__ = ["flag", "NORMAL_WEIGHT"]
