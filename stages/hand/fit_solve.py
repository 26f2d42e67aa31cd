"""The kinematic fit's linear algebra (:mod:`fgs.hand.fit`): the normal equations of the
block-sparse Jacobian (:func:`fgs.hand.fit_model.blocks`) and the damped Gauss–Newton step, by
eliminating each finger's 4 own variables (a 4 x 4 Cholesky written out per entry) and solving
the 7 x 7 Schur complement of the shared ones. Vectorised over N problems.
"""

from __future__ import annotations

import numpy as np

from fgs.hand.fit_model import FINGER_COLS, T, W

#: (3, 4) the columns of each finger's own variables, block order
OWN = FINGER_COLS[None, :] + np.arange(3)[:, None]
#: the diagonal added to a variable held at its bound: its step becomes ~0
HELD_DIAGONAL = 1e8


def chol4(a: np.ndarray, diag: np.ndarray):
    """Cholesky factors of SPD 4 x 4 matrices: ``a (..., 4, 4)`` (only the strict lower
    triangle is read) with the diagonal ``diag (..., 4)``. Returns ``(l, inv)``: ``l[i][j]``
    (i > j) the factor's entries, ``inv[i]`` the reciprocals of its diagonal, each ``(...)``.
    Written out per entry: numpy's batched LAPACK calls cost more than the arithmetic at 4 x 4."""
    l = [[None] * 4 for _ in range(4)]
    inv = [None] * 4
    for j in range(4):
        d = diag[..., j]
        for k in range(j):
            d = d - l[j][k] * l[j][k]
        inv[j] = 1.0 / np.sqrt(d)
        for i in range(j + 1, 4):
            t = a[..., i, j]
            for k in range(j):
                t = t - l[i][k] * l[j][k]
            l[i][j] = t * inv[j]
    return l, inv


def forward4(chol, b: np.ndarray) -> np.ndarray:
    """``L⁻¹ b`` for ``b (..., 4, m)`` (``chol`` from :func:`chol4`)."""
    l, inv = chol
    y = np.empty(b.shape)
    for i in range(4):
        t = b[..., i, :]
        for k in range(i):
            t = t - l[i][k][..., None] * y[..., k, :]
        np.multiply(t, inv[i][..., None], out=y[..., i, :])
    return y


def backward4(chol, y: np.ndarray) -> np.ndarray:
    """``L⁻ᵀ y`` for ``y (..., 4)``."""
    l, inv = chol
    x = [None] * 4
    for i in range(3, -1, -1):
        t = y[..., i]
        for k in range(i + 1, 4):
            t = t - l[k][i] * x[k]
        x[i] = t * inv[i]
    return np.stack(x, -1)


def normal_equations(jt: np.ndarray):
    """The pieces of JᵀJ and Jᵀr from the blocks ``jt (N,3,12,6)`` with the residual in row 7
    (:func:`fgs.hand.fit_model.blocks`): ``a (N,8,8)``, the shared variables' JᵀJ in
    ``[:7, :7]`` and Jᵀr in ``[:7, 7]`` (the fingers' sum; ``[7, 7]`` is rᵀr), and
    ``mat (N,3,4,12)``: each finger's own rows, its coupling to the shared variables in
    columns 0–6, Jᵀr in 7 and its 4 x 4 block in 8–11: the layouts the step reads in place."""
    n = len(jt)
    shared = jt[:, :, :8].transpose(0, 2, 1, 3).reshape(n, 8, 18)
    own = jt[:, :, 8:]
    a, mat = shared @ shared.transpose(0, 2, 1), own @ jt.swapaxes(-1, -2)
    # Jᵀr again as matrix-vector products: BLAS sums those in another order than a matmul's
    # column (the last bit differs), and the fit's accept decisions are that sensitive.
    a[:, :7, 7] = (shared[:, :7] @ shared[:, 7, :, None])[..., 0]
    mat[..., 7] = (own @ jt[:, :, 7, :, None])[..., 0]
    return a, mat


def lm_step(a: np.ndarray, mat: np.ndarray, lam: np.ndarray,
            held: np.ndarray | None = None, predicted: bool = False):
    """(N, 19) the damped Gauss–Newton step ``−(JᵀJ + λ(diag + 10⁻⁹)I)⁻¹ Jᵀr`` from
    :func:`normal_equations`' pieces and ``lam (N,)``.

    JᵀJ is an arrow: the 7 shared variables couple to everything, each finger's 4 only to
    themselves. Eliminating the fingers' 4 x 4 blocks (Cholesky, L⁻¹ applied to their coupling
    and gradient) leaves the 7 x 7 Schur complement, solved by LAPACK: the same system as the
    dense 19 x 19 solve, for a fraction of its cost. ``held (N, 19)`` bool: variables whose
    diagonal gets :data:`HELD_DIAGONAL`, so they take no step and the others take the step of
    the system without them (:func:`fgs.hand.fit._held`). ``predicted``: ``(step, pred)``,
    ``pred (N,)`` the linear model's decrease of rᵀr along the step, −gᵀδ + λδᵀDδ (Nielsen's
    damping compares the actual decrease with it; a held variable's extra diagonal is left
    out, its step being ~0)."""
    n = len(a)
    # The diagonals as strided views (8 x 8: every 9th entry; the 4 x 4 blocks at columns
    # 8-11 of rows of 12: every 13th from 8), without fancy indexing's copies.
    d = a.reshape(n, 64)[:, 0:63:9][:, :7].copy()
    # Isotropic damping of the rotation and translation blocks keeps the fit equivariant
    # under a rigid motion of the object (Marquardt's per-axis scaling would not be).
    d[:, W] = d[:, W].sum(1, keepdims=True) / 3  # the mean, without np.mean's overhead
    d[:, T] = d[:, T].sum(1, keepdims=True) / 3
    schur = a[:, :7, :7].copy()
    schur.reshape(n, 49)[:, ::8] += lam[:, None] * (d + 1e-9)
    df = mat.reshape(n, 3, 48)[:, :, 8::13]  # (N, 3, 4)
    dd = df + lam[:, None, None] * (df + 1e-9)
    if held is not None:
        schur.reshape(n, 49)[:, ::8] += HELD_DIAGONAL * held[:, :7]
        dd = dd + HELD_DIAGONAL * held[:, OWN]
    chol = chol4(mat[:, :, :, 8:], dd)
    w = forward4(chol, mat[:, :, :, :8])
    w = w.reshape(n, 12, 8)
    z = w.transpose(0, 2, 1) @ w  # (N, 8, 8): the fingers' sum of WᵀW
    schur -= z[:, :7, :7]
    dg = np.linalg.solve(schur, (a[:, :7, 7] - z[:, :7, 7])[..., None])
    # the fingers' right-hand sides less their coupling, one (12 x 7) product per problem
    rhs = (w[:, :, 7] - (w[:, :, :7] @ dg)[..., 0]).reshape(n, 3, 4)
    dfin = backward4(chol, rhs)  # (N, 3, 4)
    step = -np.concatenate([dg[..., 0], dfin.transpose(0, 2, 1).reshape(n, 12)], 1)
    if not predicted:
        return step
    # the model's decrease of rᵀr along the (unclipped) step δ: −2gᵀδ − δᵀJᵀJδ = −gᵀδ + λδᵀDδ
    ss, sf = dg[..., 0], dfin
    pred = (ss * (a[:, :7, 7] + lam[:, None] * (d + 1e-9) * ss)).sum(1) + \
        (sf * (mat[..., 7] + lam[:, None, None] * (df + 1e-9) * sf)).sum((1, 2))
    return step, pred
