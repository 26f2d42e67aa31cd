"""Exact, vectorised ε for three-contact grasps by enumerating the candidate facets (no qhull).

Why this works. The k edge wrenches of one contact lie on a convex k-gon in a 2-flat of wrench
space (the cone edges are an affine 2-D family, and p ↦ [f, (p − c) × f / λ] is linear in f).
A facet hyperplane H of the grasp wrench space P = conv(all 3k wrenches) supports each polygon
in one of its faces: the whole polygon ("whole", 3 affine points), an edge (2), a vertex (1), or
nothing (0); H needs 6 affinely independent points. So for three contacts every facet is of one of
the forms (edge, edge, edge) — k³ candidates —, (whole, edge, vertex) in the 6 contact orders —
6k² —, or (whole, whole, none) — 3. That is 899 candidates for k = 8, instead of qhull's
incremental construction of the ~500 facets.

Each candidate is one 3 × 3 linear system. Write a hyperplane as y · (x − x₀) = 1 with x₀ the
centroid of the wrenches (an interior point, so every facet has this form). Per contact c, with
polygon centre p_c, an orthonormal basis E_c of its plane and 2-D vertex coordinates s_j,
y · (x_cj − x₀) = α_c + g_c · s_j where g_c = E_cᵀ y and α_c = y · (p_c − x₀). Stacking the
three contacts' [g_c, α_c] into r (9 numbers), r is realisable by some y iff Nᵀ r = 0 for the
3-D null space N of the 6 × 9 matrix Bm = [E_1, p_1 − x₀, E_2, …]. A face type fixes r up to
parameters: whole → [0, 0, 1]; edge i → [0, 0, 1] + λ [ν_i, −ρ_i] (ν_i the edge's outward normal,
ρ_i its offset), valid iff λ ≥ 0; vertex j → [g, 1 − g · s_j], valid iff g lies in the vertex's
normal cone; none → free [g, α], valid iff α + max_j g · s_j ≤ 1. Every candidate has exactly
3 parameters (solved by Cramer's rule, batched), y = Bm⁺ᵀ r, and the origin's distance to a valid
hyperplane is (1 + y · x₀) / ‖y‖. ε = max(0, min over valid candidates).

Candidates are only ever supporting hyperplanes, so the result can only miss a facet, never
invent one; a grasp whose data violate the assumptions (non-planar or non-convex per-contact
polygons) or where no candidate is valid is handed to qhull.
"""

from __future__ import annotations

import numpy as np

_TOL = 1e-9


def _cramer(a: np.ndarray, b: np.ndarray, c: np.ndarray, q: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Solve [a b c] x = q for broadcast (..., 3) columns; returns x0, x1, x2 and a validity mask."""
    bxc = np.cross(b, c)
    det = np.einsum("...i,...i->...", a, bxc)
    scale = (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
             * np.linalg.norm(c, axis=-1))
    ok = np.abs(det) > 1e-12 * scale
    det = np.where(ok, det, 1.0)
    x0 = np.einsum("...i,...i->...", q, bxc) / det
    x1 = np.einsum("...i,...i->...", a, np.cross(q, c)) / det
    x2 = np.einsum("...i,...i->...", a, np.cross(b, q)) / det
    return x0, x1, x2, ok


def _distance(y: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Signed distance of the origin to y · (x − x0) = 1 (positive on the inner side)."""
    return (1.0 + np.einsum("...i,...i->...", y, x0)) / np.linalg.norm(y, axis=-1)


def epsilon_three(wrenches: np.ndarray) -> np.ndarray:
    """ε of three-contact grasps. ``wrenches : (B, 3, k, 6)``, per contact its k cone edges in
    angular order. Returns (B,) float64 ε ≥ 0. Equals :func:`fgs.quality.core.epsilon_reference`.
    """
    from fgs.quality.core import epsilon_reference  # the fallback; a cycle only at call time

    w = np.asarray(wrenches, dtype=float)
    nb, nc, k, _ = w.shape
    out = np.zeros(nb)
    if nb == 0:
        return out
    centre = w.mean(axis=2)                                   # (B, 3, 6)
    x0 = centre.mean(axis=1)                                  # (B, 6)
    d = w - centre[:, :, None, :]
    _, sv, vt = np.linalg.svd(d, full_matrices=False)         # sv (B,3,6), vt (B,3,6,6)
    basis = vt[:, :, :2, :]                                   # (B, 3, 2, 6)
    s = np.einsum("bckx,bcpx->bckp", d, basis)                # (B, 3, k, 2)
    planar = (sv[:, :, 2] <= 1e-9 * sv[:, :, 0]) & (sv[:, :, 1] > 1e-12)
    planar = planar.all(axis=1)

    # Polygon edges: outward normals nu (B,3,k,2) and offsets rho (B,3,k).
    s_next = np.roll(s, -1, axis=2)
    area = np.sum(s[..., 0] * s_next[..., 1] - s[..., 1] * s_next[..., 0], axis=2)
    sgn = np.where(area >= 0, 1.0, -1.0)[:, :, None]
    e = s_next - s
    nu = np.stack([e[..., 1], -e[..., 0]], axis=-1) * sgn[..., None]
    nu /= np.linalg.norm(nu, axis=-1, keepdims=True)
    rho = np.einsum("bckp,bckp->bck", nu, s)
    # Convexity (and angular order): every vertex on the inner side of every edge.
    support = np.einsum("bcip,bcjp->bcij", nu, s)
    convex = (support <= rho[..., None] + 1e-9 * np.abs(rho).max()).all(axis=(1, 2, 3))

    # Bm (B, 6, 9): columns [E_c0, E_c1, p_c − x0] per contact.
    cols = np.concatenate([basis, (centre - x0[:, None, :])[:, :, None, :]], axis=2)  # (B,3,3,6)
    bm = cols.reshape(nb, 9, 6).transpose(0, 2, 1)
    u, sb, vb = np.linalg.svd(bm, full_matrices=True)         # u (B,6,6) sb (B,6) vb (B,9,9)
    full = sb[:, 5] > 1e-10 * sb[:, 0]
    sb_safe = np.where(sb > 0, sb, 1.0)
    nsp = vb[:, 6:, :].transpose(0, 2, 1).reshape(nb, 3, 3, 3)          # (B, c, r, d)
    mm = (u / sb_safe[:, None, :]) @ vb[:, :6, :]                         # (B, 6, 9)
    mm = mm.reshape(nb, 6, 3, 3).transpose(0, 2, 1, 3)                    # (B, c, x, r)

    # Face-type columns, in null-space coordinates (a*, v*) and in y (m*).
    r_edge = np.concatenate([nu, -rho[..., None]], axis=-1)              # (B, c, k, r)
    a_edge = np.einsum("bcrd,bckr->bckd", nsp, r_edge)
    m_edge = np.einsum("bcxr,bckr->bckx", mm, r_edge)
    zeros = np.zeros_like(s[..., 0])
    r_v0 = np.stack([1.0 + zeros, zeros, -s[..., 0]], axis=-1)
    r_v1 = np.stack([zeros, 1.0 + zeros, -s[..., 1]], axis=-1)
    a_v0 = np.einsum("bcrd,bckr->bckd", nsp, r_v0)
    a_v1 = np.einsum("bcrd,bckr->bckd", nsp, r_v1)
    m_v0 = np.einsum("bcxr,bckr->bckx", mm, r_v0)
    m_v1 = np.einsum("bcxr,bckr->bckx", mm, r_v1)
    n_whole = nsp[:, :, 2, :]                                             # (B, c, d)
    m_whole = mm[:, :, :, 2]                                              # (B, c, x)
    q = -n_whole.sum(axis=1)                                              # (B, d)
    y0 = m_whole.sum(axis=1)                                              # (B, x)

    best = np.full(nb, np.inf)
    any_valid = np.zeros(nb, dtype=bool)

    # (edge, edge, edge): indices (B, i, j, l).
    A = a_edge[:, 0, :, None, None, :]
    Bc = a_edge[:, 1, None, :, None, :]
    C = a_edge[:, 2, None, None, :, :]
    lam0, lam1, lam2, ok = _cramer(A, Bc, C, q[:, None, None, None, :])
    y = (y0[:, None, None, None, :] + lam0[..., None] * m_edge[:, 0, :, None, None, :]
         + lam1[..., None] * m_edge[:, 1, None, :, None, :]
         + lam2[..., None] * m_edge[:, 2, None, None, :, :])
    valid = ok & (lam0 >= -_TOL) & (lam1 >= -_TOL) & (lam2 >= -_TOL)
    dist = np.where(valid, _distance(y, x0[:, None, None, None, :]), np.inf)
    best = np.minimum(best, dist.reshape(nb, -1).min(axis=1))
    any_valid |= valid.reshape(nb, -1).any(axis=1)

    # (whole c, edge d, vertex e): indices (B, i, j) with i the edge of d, j the vertex of e.
    s_prev = np.roll(s, 1, axis=2)
    for c, dd, ee in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        del c  # the whole contact only enters through q and y0
        A = a_edge[:, dd, :, None, :]
        Bc = a_v0[:, ee, None, :, :]
        C = a_v1[:, ee, None, :, :]
        lam, g1, g2, ok = _cramer(A, Bc, C, q[:, None, None, :])
        y = (y0[:, None, None, :] + lam[..., None] * m_edge[:, dd, :, None, :]
             + g1[..., None] * m_v0[:, ee, None, :, :] + g2[..., None] * m_v1[:, ee, None, :, :])
        sj = s[:, ee, None, :, :]
        to_next = s_next[:, ee, None, :, :] - sj
        to_prev = s_prev[:, ee, None, :, :] - sj
        in_cone = ((g1 * to_next[..., 0] + g2 * to_next[..., 1] <= _TOL)
                   & (g1 * to_prev[..., 0] + g2 * to_prev[..., 1] <= _TOL))
        valid = ok & (lam >= -_TOL) & in_cone
        dist = np.where(valid, _distance(y, x0[:, None, None, :]), np.inf)
        best = np.minimum(best, dist.reshape(nb, -1).min(axis=1))
        any_valid |= valid.reshape(nb, -1).any(axis=1)

    # (whole c, whole d, none e): the free block of e is [g1, g2, alpha].
    for ee in range(3):
        c, dd = [i for i in range(3) if i != ee]
        rhs = -(n_whole[:, c] + n_whole[:, dd])
        ne = nsp[:, ee]                                                   # (B, r, d)
        g1, g2, alpha, ok = _cramer(ne[:, 0], ne[:, 1], ne[:, 2], rhs)
        theta = np.stack([g1, g2, alpha], axis=-1)
        y = m_whole[:, c] + m_whole[:, dd] + np.einsum("bxr,br->bx", mm[:, ee], theta)
        top = alpha + np.max(g1[:, None] * s[:, ee, :, 0] + g2[:, None] * s[:, ee, :, 1], axis=1)
        valid = ok & (top <= 1.0 + _TOL)
        dist = np.where(valid, _distance(y, x0), np.inf)
        best = np.minimum(best, dist)
        any_valid |= valid

    good = planar & convex
    out = np.where(full & good & any_valid, np.maximum(best, 0.0), 0.0)
    # Data outside the method's assumptions (or, in theory, a grasp with no valid candidate
    # although its hull is full-dimensional) go to qhull.
    for b in np.flatnonzero(~good | (full & ~any_valid)):
        out[b] = epsilon_reference(w[b])
    return out


__all__ = ["epsilon_three"]
