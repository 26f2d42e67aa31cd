"""The kinematic fit's iterations compiled (numba): :func:`fgs.hand.fit.fit_hand` with
``engine="compiled"`` (the default) runs its Levenberg–Marquardt iterations here, one problem
at a time, where the numpy engine steps every problem of the batch at once.

The same model and the same rules as the numpy engine (:mod:`fgs.hand.fit_model`,
:mod:`fgs.hand.fit_solve`): the chains, the residual and its Jacobian, the damping (Marquardt's
or Nielsen's), the active set (``hold``), the projection onto the bounds and the stopping rules.
Only the arithmetic's order differs: the normal equations are summed entry by entry and the
damped system (19 x 19) is solved by a dense Cholesky factorisation instead of the fingers'
elimination and LAPACK's LU of the Schur complement. The last bits then differ, and with them
a few accept decisions late in a fit; ``tests/test_fit.py`` holds the two engines to the same
fits. At these sizes (19 variables, 18 residuals) numpy's cost is its per-call overhead and its
temporaries, not the arithmetic, which is why this engine exists (docs/fit.md, "The compiled
engine").

Frames are the object frame, lengths m, angles rad. The state of problem i: ``x[i] (19,)`` (the
columns of :mod:`fgs.hand.fit_model`; the palm's 6 are always 0), ``rot[i] (3, 3)`` and
``trans[i] (3,)`` the palm pose, ``cost[i]``, the damping ``lam[i]`` and Nielsen's ``nu[i]``,
``active[i]`` whether it still iterates.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from numba import njit

from fgs.hand.fit_model import FitHand

log = logging.getLogger(__name__)

_HELD = 1e8  # = fgs.hand.fit_solve.HELD_DIAGONAL
_warm = False


def constants(h: FitHand) -> tuple:
    """The hand's constants as the kernel reads them: origins (3 levels, 3 fingers, 3, 4), axes
    (3, 3, 3), has_spread (3,) float, the face rotation (3, 3), (length, offset, ratio) and the
    bounds x_lo, x_hi (19,) with the distal upper limits (3,)."""
    origins = np.stack([lv[0] for lv in h.levels]).astype(float)
    axes = np.stack([lv[1] for lv in h.levels]).astype(float)
    scal = np.array([h.length, h.offset, h.ratio], float)
    return (np.ascontiguousarray(origins), np.ascontiguousarray(axes),
            h.has_spread.astype(float), np.ascontiguousarray(h.face, dtype=float), scal,
            np.asarray(h.x_lo, float), np.asarray(h.x_hi, float),
            np.asarray(h.hi[h.dist], float))


def warm() -> float:
    """Compile the kernel, or load it from numba's cache, by iterating one problem; seconds
    taken (0 once done in this process). The first call in a fresh clone compiles for 10–12 s,
    a later process loads it in under a second: :class:`fgs.plan.checks.FinalCheck` calls this when it
    is built, so that the one-time cost is not charged to the first round a run times."""
    global _warm
    if _warm:
        return 0.0
    t0 = time.perf_counter()
    z3, eye = np.zeros((1, 3)), np.eye(3)[None].copy()
    origins = np.zeros((3, 3, 3, 4))
    origins[..., :3] = np.eye(3)
    axes = np.zeros((3, 3, 3))
    axes[..., 2] = 1.0
    iterate(0, 1, np.ones(1, np.bool_), np.zeros((1, 19)), eye, np.zeros((1, 3)), np.zeros(1),
            np.full(1, 1e-3), np.full(1, 2.0), np.zeros((1, 3, 3)), np.zeros((1, 3, 3)), z3,
            origins, axes, np.ones(3), np.eye(3), np.array([0.048, 0.0095, 1 / 3]),
            np.full(19, -1.0), np.full(19, 1.0), np.ones(3), 0.0057, 1e-6, False, 0)
    _warm = True
    took = time.perf_counter() - t0
    log.info("the fit's compiled kernel ready in %.2f s", took)
    return took


@njit(cache=True, error_model="numpy")
def _rodrigues(axis, q, out):
    """``out (3, 3)`` the rotation by ``q`` about the unit ``axis (3,)``."""
    s, c = np.sin(q), np.cos(q)
    x, y, z = axis[0], axis[1], axis[2]
    t = 1.0 - c
    out[0, 0] = 1.0 + t * (x * x - 1.0)
    out[1, 1] = 1.0 + t * (y * y - 1.0)
    out[2, 2] = 1.0 + t * (z * z - 1.0)
    out[0, 1] = -s * z + t * x * y
    out[1, 0] = s * z + t * x * y
    out[0, 2] = s * y + t * x * z
    out[2, 0] = -s * y + t * x * z
    out[1, 2] = -s * x + t * y * z
    out[2, 1] = s * x + t * y * z


@njit(cache=True, error_model="numpy")
def _model(x, rot, trans, target, target_n, pivot, origins, axes, has_spread, face, scal, wn,
           jt, res, work):
    """The residual ``res (18,)`` and the Jacobian's nonzero entries ``jt (3, 11, 6)`` (per
    finger: the 7 shared variables, then its proximal, extra, s and w; columns: the position
    and normal residuals) at one state. Returns the cost rᵀr. ``work (13, 6)``: scratch
    (allocations inside the loop of iterations would cost a third of the time)."""
    length, offset, ratio = scal[0], scal[1], scal[2]
    r = work[0:3, 0:3]
    m = work[0:3, 3:6]
    rq = work[3:6, 0:3]
    org = work[3:6, 3:6]  # the joint origins of the finger's 3 levels (row = level)
    ax = work[6:9, 0:3]
    t = work[6, 3:6]
    p, n, dps, dpw = work[7, 3:6], work[8, 3:6], work[9, 0:3], work[9, 3:6]
    mv = work[10:13]
    cost = 0.0
    for f in range(3):
        q0 = x[6] if has_spread[f] > 0.0 else 0.0
        qs = (q0, x[7 + f], ratio * x[7 + f] + x[10 + f])
        for i in range(3):
            for j in range(3):
                r[i, j] = rot[i, j]
            t[i] = trans[i]
        for lv in range(3):
            o = origins[lv, f]
            for i in range(3):
                ti = t[i]
                for k in range(3):
                    ti += r[i, k] * o[k, 3]
                t[i] = ti
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += r[i, k] * o[k, j]
                    m[i, j] = acc
            _rodrigues(axes[lv, f], qs[lv], rq)
            for i in range(3):
                for j in range(3):
                    r[i, j] = m[i, 0] * rq[0, j] + m[i, 1] * rq[1, j] + m[i, 2] * rq[2, j]
            a = axes[lv, f]
            for i in range(3):
                ax[lv, i] = m[i, 0] * a[0] + m[i, 1] * a[1] + m[i, 2] * a[2]
                org[lv, i] = t[i]
        s, w = x[13 + f], x[16 + f]
        beta = min(max((s - length) / offset, 0.0), np.pi / 2)
        on_face = s <= length
        sb, cb = np.sin(beta), np.cos(beta)
        u = s if on_face else length + offset * sb
        v = offset * cb
        for i in range(3):
            f0 = r[i, 0] * face[0, 0] + r[i, 1] * face[1, 0] + r[i, 2] * face[2, 0]
            f1 = r[i, 0] * face[0, 1] + r[i, 1] * face[1, 1] + r[i, 2] * face[2, 1]
            f2 = r[i, 0] * face[0, 2] + r[i, 1] * face[1, 2] + r[i, 2] * face[2, 2]
            p[i] = f0 * u + f1 * v + f2 * w + t[i]
            n[i] = f0 * sb + f1 * cb
            dps[i] = f0 * cb - f1 * sb
            dpw[i] = f2
        kt = 0.0 if on_face else 1.0 / offset
        for i in range(3):
            e = p[i] - target[f, i]
            en = wn * (n[i] + target_n[f, i])
            res[6 * f + i] = e
            res[6 * f + 3 + i] = en
            cost += e * e + en * en
        # the palm's rotation about the unit axes through the pivot, its translation
        lv0, lv1, lv2 = p[0] - pivot[0], p[1] - pivot[1], p[2] - pivot[2]
        wn0, wn1, wn2 = wn * n[0], wn * n[1], wn * n[2]
        jt[f, 0, 0], jt[f, 0, 1], jt[f, 0, 2] = 0.0, -lv2, lv1
        jt[f, 1, 0], jt[f, 1, 1], jt[f, 1, 2] = lv2, 0.0, -lv0
        jt[f, 2, 0], jt[f, 2, 1], jt[f, 2, 2] = -lv1, lv0, 0.0
        jt[f, 0, 3], jt[f, 0, 4], jt[f, 0, 5] = 0.0, -wn2, wn1
        jt[f, 1, 3], jt[f, 1, 4], jt[f, 1, 5] = wn2, 0.0, -wn0
        jt[f, 2, 3], jt[f, 2, 4], jt[f, 2, 5] = -wn1, wn0, 0.0
        for k in range(3):
            for c in range(6):
                jt[f, 3 + k, c] = 0.0
            jt[f, 3 + k, k] = 1.0
        # revolute joint at origin o about a: the point moves by a x (p - o), the normal by a x n
        for lv in range(3):
            a0, a1, a2 = ax[lv, 0], ax[lv, 1], ax[lv, 2]
            b0, b1, b2 = p[0] - org[lv, 0], p[1] - org[lv, 1], p[2] - org[lv, 2]
            mv[lv, 0] = a1 * b2 - a2 * b1
            mv[lv, 1] = a2 * b0 - a0 * b2
            mv[lv, 2] = a0 * b1 - a1 * b0
            mv[lv, 3] = a1 * wn2 - a2 * wn1
            mv[lv, 4] = a2 * wn0 - a0 * wn2
            mv[lv, 5] = a0 * wn1 - a1 * wn0
        for c in range(6):
            jt[f, 6, c] = mv[0, c] * has_spread[f]
            jt[f, 7, c] = mv[1, c] + ratio * mv[2, c]
            jt[f, 8, c] = mv[2, c]
        for i in range(3):
            jt[f, 9, i] = dps[i]
            jt[f, 9, 3 + i] = wn * dps[i] * kt
            jt[f, 10, i] = dpw[i]
            jt[f, 10, 3 + i] = 0.0
    return cost


@njit(cache=True, error_model="numpy")
def _normal(jt, res, hmat, g):
    """``hmat (19, 19)`` = JᵀJ and ``g (19,)`` = Jᵀr from the blocks of :func:`_model`."""
    for i in range(19):
        g[i] = 0.0
        for j in range(19):
            hmat[i, j] = 0.0
    for f in range(3):
        for a in range(11):
            ca = a if a < 7 else 3 * a - 14 + f  # the finger's own: 7 + f, 10 + f, ...
            acc = 0.0
            for c in range(6):
                acc += jt[f, a, c] * res[6 * f + c]
            g[ca] += acc
            for b in range(a + 1):
                acc = 0.0
                for c in range(6):
                    acc += jt[f, a, c] * jt[f, b, c]
                hmat[ca, b if b < 7 else 3 * b - 14 + f] += acc
    for i in range(19):
        for j in range(i):
            hmat[j, i] = hmat[i, j]


@njit(cache=True, error_model="numpy")
def _step(hmat, g, lam, held, step, lm):
    """The damped Gauss–Newton step −(JᵀJ + λ(D + 10⁻⁹) + 10⁸·held)⁻¹ Jᵀr into ``step`` by a
    dense Cholesky factorisation; D is JᵀJ's diagonal with the rotation's and the translation's
    3 entries each replaced by their mean (isotropic, so the fit is rigid-motion equivariant).
    Returns the model's predicted decrease −gᵀδ + λδᵀDδ, or NaN when the system is not
    positive definite (the step is then refused). ``lm (21, 19)``: scratch."""
    d = lm[19]
    y = lm[20]
    for i in range(19):
        d[i] = hmat[i, i]
    mw = (d[0] + d[1] + d[2]) / 3
    mt = (d[3] + d[4] + d[5]) / 3
    for i in range(3):
        d[i] = mw
        d[3 + i] = mt
    for i in range(19):
        for j in range(i + 1):
            lm[i, j] = hmat[i, j]
        lm[i, i] += lam * (d[i] + 1e-9) + (_HELD if held[i] else 0.0)
    for j in range(19):
        acc = lm[j, j]
        for k in range(j):
            acc -= lm[j, k] * lm[j, k]
        if not acc > 0.0:
            return np.nan
        ljj = np.sqrt(acc)
        lm[j, j] = ljj
        for i in range(j + 1, 19):
            acc = lm[i, j]
            for k in range(j):
                acc -= lm[i, k] * lm[j, k]
            lm[i, j] = acc / ljj
    for i in range(19):
        acc = g[i]
        for k in range(i):
            acc -= lm[i, k] * y[k]
        y[i] = acc / lm[i, i]
    for i in range(18, -1, -1):
        acc = y[i]
        for k in range(i + 1, 19):
            acc -= lm[k, i] * step[k]
        step[i] = acc / lm[i, i]
    pred = 0.0
    for i in range(19):  # with dg = −δ: Σ dg (g + λ(D + 10⁻⁹) dg)
        pred += step[i] * (g[i] + lam * (d[i] + 1e-9) * step[i])
        step[i] = -step[i]
    return pred


@njit(cache=True, error_model="numpy")
def iterate(it_lo, it_hi, active, x, rot, trans, cost, lam, nu, target, target_n, pivot,
            origins, axes, has_spread, face, scal, x_lo, x_hi, dist_hi, wn, min_gain,
            nielsen, hold):
    """Run iterations ``it_lo ... it_hi − 1`` of every problem with ``active`` set, updating
    its state in place (only their count matters; the cost and the normal equations are
    recomputed from the state on entry, so a second call goes on where the first stopped);
    a problem that stops (its cost below 10⁻¹², its damping past 10⁶, or an accepted step
    gaining less than ``min_gain`` of its cost) gets ``active`` False.
    ``hold``: 0 none, 1 joints, 2 all (:func:`fgs.hand.fit._held`)."""
    ratio = scal[2]
    jt = np.empty((3, 11, 6))
    res = np.empty(18)
    work = np.empty((13, 6))
    hmat = np.empty((19, 19))
    lmw = np.empty((21, 19))
    g = np.empty(19)
    step = np.empty(19)
    held = np.zeros(19, np.bool_)
    xn = np.empty(19)
    rn = np.empty((3, 3))
    tn = np.empty(3)
    rs = np.empty((3, 3))
    ax = np.empty(3)
    for i in range(len(x)):
        if not active[i]:
            continue
        cost[i] = _model(x[i], rot[i], trans[i], target[i], target_n[i], pivot[i], origins,
                         axes, has_spread, face, scal, wn, jt, res, work)
        _normal(jt, res, hmat, g)
        for _ in range(it_lo, it_hi):
            if hold > 0:
                for k in range(19):
                    xk = x[i, k]
                    hi = x_hi[k]
                    if 10 <= k < 13:
                        hi = max(dist_hi[k - 10] - ratio * x[i, k - 3], 0.0)
                    held[k] = ((xk <= x_lo[k]) and g[k] > 0.0) or ((xk >= hi) and g[k] < 0.0)
                    if hold == 1 and k >= 13:
                        held[k] = False
            pred = _step(hmat, g, lam[i], held, step, lmw)
            ok = pred == pred  # not NaN
            cost_new = np.inf
            if ok:
                for k in range(19):
                    v = x[i, k] + step[k] if k >= 6 else x[i, k]
                    xn[k] = min(max(v, x_lo[k]), x_hi[k])
                for f in range(3):
                    xn[10 + f] = min(xn[10 + f], max(dist_hi[f] - ratio * xn[7 + f], 0.0))
                th = np.sqrt(step[0] ** 2 + step[1] ** 2 + step[2] ** 2)
                inv = 1.0 / max(th, 1e-300)
                ax[0], ax[1], ax[2] = step[0] * inv, step[1] * inv, step[2] * inv
                _rodrigues(ax, th, rs)
                for a in range(3):
                    acc = pivot[i, a] + step[3 + a]
                    for b in range(3):
                        acc += rs[a, b] * (trans[i, b] - pivot[i, b])
                        rn[a, b] = rs[a, 0] * rot[i, 0, b] + rs[a, 1] * rot[i, 1, b] + \
                            rs[a, 2] * rot[i, 2, b]
                    tn[a] = acc
                cost_new = _model(xn, rn, tn, target[i], target_n[i], pivot[i], origins, axes,
                                  has_spread, face, scal, wn, jt, res, work)
                ok = cost_new < cost[i]
            gain = cost[i] - cost_new
            if ok:
                x[i, :] = xn
                rot[i, :, :] = rn
                trans[i, :] = tn
                cost[i] = cost_new
                _normal(jt, res, hmat, g)
            if nielsen:
                if ok:
                    rho = min(gain / max(pred, 1e-300), 1.0)
                    new = lam[i] * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu[i] = 2.0
                else:
                    new = lam[i] * nu[i]
                    nu[i] = nu[i] * 2.0
            else:
                new = lam[i] * 0.3 if ok else lam[i] * 10.0
            lam[i] = min(max(new, 1e-9), 1e9)
            if cost[i] < 1e-12 or lam[i] > 1e6 or (ok and gain < min_gain * cost[i]):
                active[i] = False
                break
