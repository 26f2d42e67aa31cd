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

from dataclasses import dataclass

import numpy as np

_TOL = 1e-9
#: |ε| below this is round-off, not force closure: a contact set whose wrench hull has the
#: origin on its boundary (two antiparallel contacts on parallel faces, say) computes as ±1e-16
#: in either evaluator, and counting that as Q > 0 passed grasps the simulator never held.
EPS_ZERO = 1e-9

# The six orders (whole c, edge d, vertex e) and, for (whole, whole, none), the free contact.
_EDGE_OF = np.array([1, 2, 0, 2, 0, 1])
_VERTEX_OF = np.array([2, 1, 2, 0, 1, 0])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~30 µs of axis handling per call; the search calls this thousands of times.
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _cramer(a: np.ndarray, b: np.ndarray, c: np.ndarray, q: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Solve [a b c] x = q for broadcast (..., 3) columns; returns x0, x1, x2 and a validity mask."""
    bxc = _cross(b, c)
    det = _dot(a, bxc)
    scale = np.sqrt(_dot(a, a) * _dot(b, b) * _dot(c, c))
    ok = np.abs(det) > 1e-12 * scale
    inv = 1.0 / np.where(ok, det, 1.0)
    x0 = _dot(q, bxc) * inv
    x1 = _dot(a, _cross(q, c)) * inv
    x2 = _dot(a, _cross(b, q)) * inv
    return x0, x1, x2, ok


def _diag(gram: np.ndarray, s: slice) -> np.ndarray:
    """Diagonal entries (B, k) of a Gram matrix (B, V, V) over the index range ``s``."""
    idx = np.arange(s.start, s.stop)
    return gram[:, idx, idx]


def _distance(y: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Signed distance of the origin to y · (x − x0) = 1 (positive on the inner side)."""
    return (1.0 + np.einsum("...i,...i->...", y, x0)) / np.sqrt(np.einsum("...i,...i->...", y, y))


@dataclass(frozen=True)
class Polygons:
    """Each contact's cone edges as a planar convex polygon in wrench space (leading dims ...).

    centre (..., 6); basis (..., 2, 6) orthonormal; s (..., k, 2) vertex coordinates;
    faces (..., 3k, 3): the r-blocks of the k edges ([ν, −ρ]) then the 2 × k vertex columns;
    to_next, to_prev (..., k, 2): s_{j±1} − s_j; ok (...): planar and convex.
    """

    centre: np.ndarray
    basis: np.ndarray
    s: np.ndarray
    faces: np.ndarray
    to_next: np.ndarray
    to_prev: np.ndarray
    ok: np.ndarray

    def take(self, index: np.ndarray) -> Polygons:
        return Polygons(*(getattr(self, f)[index] for f in
                          ("centre", "basis", "s", "faces", "to_next", "to_prev", "ok")))


def polygons(wrenches: np.ndarray) -> Polygons:
    """The :class:`Polygons` of per-contact cone wrenches ``(..., k, 6)`` in angular order."""
    w = np.asarray(wrenches, dtype=float)
    k = w.shape[-2]
    centre = w.mean(axis=-2)
    d = w - centre[..., None, :]
    _, sv, vt = np.linalg.svd(d, full_matrices=False)
    basis = vt[..., :2, :]
    s = np.einsum("...kx,...px->...kp", d, basis)
    planar = (sv[..., 2] <= 1e-9 * sv[..., 0]) & (sv[..., 1] > 1e-12)
    s_next = np.roll(s, -1, axis=-2)
    s_prev = np.roll(s, 1, axis=-2)
    area = np.sum(s[..., 0] * s_next[..., 1] - s[..., 1] * s_next[..., 0], axis=-1)
    sgn = np.where(area >= 0, 1.0, -1.0)[..., None]
    e = s_next - s
    nu = np.stack([e[..., 1] * sgn, -e[..., 0] * sgn], axis=-1)
    nu /= np.linalg.norm(nu, axis=-1, keepdims=True)
    rho = np.einsum("...kp,...kp->...k", nu, s)
    support = np.einsum("...ip,...jp->...ij", nu, s)
    tol = 1e-9 * np.abs(rho).max(axis=-1, keepdims=True)[..., None]
    convex = (support <= rho[..., None] + tol).all(axis=(-2, -1))
    zeros = np.zeros_like(s[..., 0])
    faces = np.concatenate([
        np.concatenate([nu, -rho[..., None]], axis=-1),
        np.stack([1.0 + zeros, zeros, -s[..., 0]], axis=-1),
        np.stack([zeros, 1.0 + zeros, -s[..., 1]], axis=-1),
    ], axis=-2)
    del k
    return Polygons(centre=centre, basis=basis, s=s, faces=faces, to_next=s_next - s,
                    to_prev=s_prev - s, ok=planar & convex)


def epsilon_three(wrenches: np.ndarray) -> np.ndarray:
    """ε of three-contact grasps. ``wrenches : (B, 3, k, 6)``, per contact its k cone edges in
    angular order. Returns (B,) float64 ε ≥ 0. Equals :func:`fgs.quality.core.epsilon_reference`.
    """
    w = np.asarray(wrenches, dtype=float)
    if len(w) == 0:
        return np.zeros(0)
    return epsilon_polygons(polygons(w), w)


def epsilon_polygons(poly: Polygons, wrenches: np.ndarray | None = None,
                     signed: bool = False) -> np.ndarray:
    """ε of three-contact grasps given their contacts' polygons (leading dims (B, 3)).
    ``wrenches (B, 3, k, 6)`` are only needed for the qhull fallback (rebuilt from poly if None).
    ``signed``: where the origin lies outside the hull return the (negative) signed distance of
    the origin to the facet it violates most instead of 0 (see :func:`epsilon_reference`)."""
    from fgs.quality.core import epsilon_reference  # the fallback; a cycle only at call time

    nb = poly.centre.shape[0]
    k = poly.s.shape[-2]
    if nb == 0:
        return np.zeros(0)
    centre, basis, s = poly.centre, poly.basis, poly.s
    x0 = centre.mean(axis=1)                                              # (B, 6)
    # Bm (B, 6, 9): columns [E_c0, E_c1, p_c − x0] per contact.
    cols = np.concatenate([basis, (centre - x0[:, None, :])[:, :, None, :]], axis=2)  # (B,3,3,6)
    bm = cols.reshape(nb, 9, 6).transpose(0, 2, 1)
    u, sb, vb = np.linalg.svd(bm, full_matrices=True)         # u (B,6,6) sb (B,6) vb (B,9,9)
    full = sb[:, 5] > 1e-10 * sb[:, 0]
    sb_safe = np.where(sb > 0, sb, 1.0)
    nsp = vb[:, 6:, :].transpose(0, 2, 1).reshape(nb, 3, 3, 3)          # (B, c, r, d)
    mm = (u / sb_safe[:, None, :]) @ vb[:, :6, :]                         # (B, 6, 9)
    mm = mm.reshape(nb, 6, 3, 3).transpose(0, 2, 1, 3)                    # (B, c, x, r)

    # Face-type columns in null-space coordinates (a_*) and in y (m_*).
    a_all = np.einsum("bcrd,bckr->bckd", nsp, poly.faces)                # (B, c, 3k, d)
    m_all = np.einsum("bcxr,bckr->bckx", mm, poly.faces)                 # (B, c, 3k, x)
    a_edge, a_v0, a_v1 = a_all[:, :, :k], a_all[:, :, k:2 * k], a_all[:, :, 2 * k:]
    n_whole = nsp[:, :, 2, :]                                             # (B, c, d)
    m_whole = mm[:, :, :, 2]                                              # (B, c, x)
    q = -n_whole.sum(axis=1)                                              # (B, d)
    y0 = m_whole.sum(axis=1)                                              # (B, x)

    # A candidate's y is y0 + Σ θ_t m_t, so its distance (1 + y·x0)/‖y‖ needs only the dot
    # products among y0 and the m's: one Gram matrix instead of a 6-vector per candidate.
    vecs = np.concatenate([y0[:, None, :], m_all.reshape(nb, 9 * k, 6)], axis=1)   # (B, V, 6)
    gram = vecs @ vecs.transpose(0, 2, 1)                                           # (B, V, V)
    vx = np.einsum("bvx,bx->bv", vecs, x0)                                          # (B, V)

    def face(c: int, part: int) -> slice:
        start = 1 + c * 3 * k + part * k
        return slice(start, start + k)

    # (edge, edge, edge): indices (B, i, j, l).
    lam0, lam1, lam2, ok = _cramer(a_edge[:, 0, :, None, None, :], a_edge[:, 1, None, :, None, :],
                                   a_edge[:, 2, None, None, :, :], q[:, None, None, None, :])
    e0, e1, e2 = face(0, 0), face(1, 0), face(2, 0)
    num = (1.0 + vx[:, 0, None, None, None] + lam0 * vx[:, e0, None, None]
           + lam1 * vx[:, None, e1, None] + lam2 * vx[:, None, None, e2])
    ysq = (gram[:, 0, 0, None, None, None]
           + lam0 * (2 * gram[:, 0, e0, None, None] + lam0 * _diag(gram, e0)[:, :, None, None])
           + lam1 * (2 * gram[:, 0, None, e1, None] + lam1 * _diag(gram, e1)[:, None, :, None])
           + lam2 * (2 * gram[:, 0, None, None, e2] + lam2 * _diag(gram, e2)[:, None, None, :])
           + 2 * lam0 * lam1 * gram[:, e0, e1][..., None]
           + 2 * lam0 * lam2 * gram[:, e0, e2][:, :, None, :]
           + 2 * lam1 * lam2 * gram[:, e1, e2][:, None, :, :])
    valid = ok & (lam0 >= -_TOL) & (lam1 >= -_TOL) & (lam2 >= -_TOL)
    dist = np.where(valid, num / np.sqrt(np.maximum(ysq, 1e-300)), np.inf)
    best = dist.reshape(nb, -1).min(axis=1)
    any_valid = valid.reshape(nb, -1).any(axis=1)

    # (whole c, edge d, vertex e), the six orders at once: indices (B, order, i, j).
    de, ve = _EDGE_OF, _VERTEX_OF
    lam, g1, g2, ok = _cramer(a_edge[:, de, :, None, :], a_v0[:, ve, None, :, :],
                              a_v1[:, ve, None, :, :], q[:, None, None, None, :])
    ie = 1 + de[:, None] * 3 * k + np.arange(k)[None, :]               # (order, i) edges of d
    iv0 = 1 + ve[:, None] * 3 * k + k + np.arange(k)[None, :]          # (order, j) vertices of e
    iv1 = iv0 + k
    num = (1.0 + vx[:, 0, None, None, None] + lam * vx[:, ie][..., None]
           + g1 * vx[:, iv0][:, :, None, :] + g2 * vx[:, iv1][:, :, None, :])
    g00 = gram[:, 0, 0, None, None, None]
    ysq = (g00 + lam * (2 * gram[:, 0, ie][..., None] + lam * gram[:, ie, ie][..., None])
           + g1 * (2 * gram[:, 0, iv0][:, :, None, :] + g1 * gram[:, iv0, iv0][:, :, None, :])
           + g2 * (2 * gram[:, 0, iv1][:, :, None, :] + g2 * gram[:, iv1, iv1][:, :, None, :])
           + 2 * lam * g1 * gram[:, ie[:, :, None], iv0[:, None, :]]
           + 2 * lam * g2 * gram[:, ie[:, :, None], iv1[:, None, :]]
           + 2 * g1 * g2 * gram[:, iv0, iv1][:, :, None, :])
    tn = poly.to_next[:, ve, None, :, :]
    tp = poly.to_prev[:, ve, None, :, :]
    in_cone = ((g1 * tn[..., 0] + g2 * tn[..., 1] <= _TOL)
               & (g1 * tp[..., 0] + g2 * tp[..., 1] <= _TOL))
    valid = ok & (lam >= -_TOL) & in_cone
    dist = np.where(valid, num / np.sqrt(np.maximum(ysq, 1e-300)), np.inf)
    best = np.minimum(best, dist.reshape(nb, -1).min(axis=1))
    any_valid |= valid.reshape(nb, -1).any(axis=1)

    # (whole, whole, none e) for e = 0, 1, 2: the free block of e is [g1, g2, alpha].
    rhs = q[:, None, :] + n_whole                                         # (B, e, d)
    g1, g2, alpha, ok = _cramer(nsp[:, :, 0], nsp[:, :, 1], nsp[:, :, 2], rhs)
    theta = np.stack([g1, g2, alpha], axis=-1)                            # (B, e, r)
    y = y0[:, None, :] - m_whole + np.einsum("bexr,ber->bex", mm, theta)
    top = alpha + np.max(g1[..., None] * s[..., 0] + g2[..., None] * s[..., 1], axis=-1)
    valid = ok & (top <= 1.0 + _TOL)
    dist = np.where(valid, _distance(y, x0[:, None, :]), np.inf)
    best = np.minimum(best, dist.min(axis=1))
    any_valid |= valid.any(axis=1)

    good = poly.ok.all(axis=1)
    out = np.where(full & good & any_valid, best if signed else np.maximum(best, 0.0), 0.0)
    out = np.where(np.abs(out) < EPS_ZERO, 0.0, out)
    # Data outside the method's assumptions (or, in theory, a grasp with no valid candidate
    # although its hull is full-dimensional) go to qhull.
    fallback = np.flatnonzero(~good | (full & ~any_valid))
    if len(fallback):
        if wrenches is None:
            wrenches = centre[..., None, :] + np.einsum("bckp,bcpx->bckx", s, basis)
        for b in fallback:
            out[b] = epsilon_reference(wrenches[b], signed=signed)
    return out


__all__ = ["Polygons", "polygons", "epsilon_three", "epsilon_polygons"]
