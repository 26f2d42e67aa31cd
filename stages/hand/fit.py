"""The kinematic fit of the hand to three contacts: realization step 1, done exactly, in numpy.

Given target contacts with outward object normals (finger order F1, F2, F3) and seed postures,
solve for the palm pose and the 7 actuated joints (one spread, three proximal, three distal)
that put a point of each distal link's contact surface on its contact, with the surface's
normal opposing the object's normal there.

The contact surface of a distal link is the line the hand file describes (``pad``): the inner
face (``u`` in [0, length] at ``v = offset``) continued round the tip (the arc of radius
``offset`` about ``(u = length, v = 0)``, normal turning from the face normal to the finger's
direction), swept across the face (``z`` = ``w``). A surface point is addressed by ``s``, the arc
length along that line (m, 0 ... length + offset·π/2), and ``w`` (m, across).

Variables per problem (19): a palm twist about the targets' centroid (rotation 3, translation
3, object frame), spread, proximal ×3, ``extra`` ×3 (distal = ratio·proximal + extra, extra ≥ 0:
the coupling with the breakaway allowed, distal ≤ its limit), ``s`` ×3 and ``w`` ×3.

Residuals per finger (6): the surface point minus the target (placed ``standoff`` outside the
object along its normal, so the pad rests just within the simulator's contact distance without
penetrating), and ``normal_weight`` × (finger normal + object normal), which is the angle between
the two to first order (``normal_weight`` m per rad: 10° ↔ 1 mm at the default).

Solver: projected Levenberg–Marquardt with the analytic Jacobian (revolute joints: ``a × (p −
o)``), every problem of the batch stepped at once (``engine="numpy"``; the default,
``compiled``, runs the same iterations one problem at a time in :mod:`fgs.hand.fit_kernel`:
the same fits to round-off, which flips a few accept decisions late in a fit); the step is
accepted where it lowers the
problem's cost; the damping λ follows Marquardt's rule, or Nielsen's (``damping``). A
problem stops once an accepted step gains less than ``min_gain`` of its cost or its damping
grows past 10⁶ (stalled). ``hold`` (an option, off by default: docs/fit.md,
"The active set") holds the variables at a bound that the descent direction pushes out of it
for the step, instead of clipping a step solved as if they could move. After a quarter of the
iterations only each hypothesis' ``keep`` best seeds go on. The model (chains, residual, the
Jacobian in per-finger blocks) is :mod:`fgs.hand.fit_model`, the step (normal equations, the fingers
eliminated, the 7 x 7 Schur complement solved) :mod:`fgs.hand.fit_solve`; the normal equations
are formed once per accepted state, where its geometry is at hand. :func:`residual_reference`
is the scalar cross-check of the residual (the Jacobian is checked against its finite
differences in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.hand.fit_model import (
    AC,
    EX,
    N_VARS,
    FitHand,
    Geo,
    S,
    T,
    W,
    blocks,
    geometry,
    residual,
    rotvec,
    state_from_joints,
)
from fgs.hand.fit_solve import OWN, lm_step, normal_equations
from fgs.hand.model import HandModel


@dataclass(frozen=True)
class FitResult:
    """The best fit per hypothesis (B of them), object frame, m / rad.

    palm2obj (B,4,4); joints (B,8) rad, ``JOINT_NAMES`` order
    points, normals (B,3,3): the finger surface points and their outward finger normals (object)
    local_points, local_normals (B,3,3): the same in each distal link's frame
    surface (B,3) m: arc length s along face + tip; across (B,3) m: w
    on_tip (B,3) bool: the point lies on the tip round (s > pad length)
    position_error (B,3) m: |point − target| (target = contact + standoff · normal)
    normal_error (B,3) rad: angle between the finger normal and the inward object normal
    cost (B,): the weighted squared residual; seed (B,) int: the seed that gave the best fit
    """

    palm2obj: np.ndarray
    joints: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    local_points: np.ndarray
    local_normals: np.ndarray
    surface: np.ndarray
    across: np.ndarray
    on_tip: np.ndarray
    position_error: np.ndarray
    normal_error: np.ndarray
    cost: np.ndarray
    seed: np.ndarray

    def take(self, index: np.ndarray) -> FitResult:
        """The fits at ``index`` (any integer index array over the leading axis)."""
        return FitResult(**{k: getattr(self, k)[index] for k in self.__dataclass_fields__})

    def feasible(self, position_max: float, normal_max: float) -> np.ndarray:
        """(B,) bool: every finger within ``position_max`` m and ``normal_max`` rad."""
        return (self.position_error.max(1) <= position_max) & (self.normal_error.max(1) <= normal_max)


def surface_of(hand: HandModel, local_points: np.ndarray) -> np.ndarray:
    """Arc length ``s`` (m) of distal-link points ``(..., 3)`` projected onto the contact line."""
    pad = hand.pad
    p = np.asarray(local_points, float) @ pad.face2link[:3, :3]  # face coordinates
    u, v = p[..., 0], p[..., 1]
    beta = np.arctan2(np.maximum(u - pad.length, 0.0), np.maximum(v, 1e-12))
    return np.where(u <= pad.length, np.clip(u, 0.0, pad.length), pad.length + pad.offset * beta)


def fit_hand(
    hand: HandModel,
    contacts: np.ndarray,
    normals_out: np.ndarray,
    seed_palm2obj: np.ndarray,
    seed_joints: np.ndarray,
    seed_surface: np.ndarray | None = None,
    *,
    normal_weight: float = 0.001 / np.radians(10.0),
    standoff: float = 0.0005,
    across_max: float = 0.00575,
    iterations: int = 40,
    keep: int = 3,
    prune_penalty=None,
    best: bool = True,
    hold: str = "none",
    min_gain: float = 1e-6,
    damping: str = "marquardt",
    engine: str = "compiled",
) -> FitResult:
    """Fit the hand to B contact sets from S seeds each; the best seed's fit is returned (with
    ``best=False`` every seed's, hypothesis-major: row ``b * S + s``).

    contacts      : (B, 3, 3) float64, m, object frame, finger order F1, F2, F3
    normals_out   : (B, 3, 3) float64, unit, outward object normals at the contacts
    seed_palm2obj : (B, S, 4, 4) float64 initial palm poses
    seed_joints   : (B, S, 8) float64 rad initial joints (made drive-reachable by projection)
    seed_surface  : (B, S, 3) float64 m initial ``s`` per finger (None: the pad centre)
    hold          : none, joints or all: which variables at a bound the descent direction
                    pushes out of it are held for the step (:func:`_held`)
    min_gain      : a problem stops when an accepted step lowers its cost by less than this
                    fraction of it
    damping       : marquardt (λ x 0.3 after an accepted step, x 10 after a refused one) or
                    nielsen (by the ratio of the actual to the predicted decrease; about 0.9 of
                    the steps are accepted against 0.6: docs/fit.md, "Nielsen's damping")
    engine        : compiled (the iterations one problem at a time, :mod:`fgs.hand.fit_kernel`)
                    or numpy (every problem of the batch stepped at once): the same fit to
                    round-off, which flips a few late accept decisions (docs/fit.md, "The
                    compiled engine")
    keep          : after a quarter of the iterations only the ``keep`` best seeds of each
                    hypothesis are iterated further: lowest cost, after those that
                    ``prune_penalty(palm2obj (n,4,4), joints (n,8)) -> (n,)`` (≥ 0; > 0: worse,
                    e.g. a posture already deep in the object) ranks last; it is asked only
                    about the seeds that may be kept (:func:`_prune_scores`)
    """
    if damping not in ("marquardt", "nielsen"):
        raise ValueError(f"damping must be marquardt or nielsen, not {damping!r}")
    if engine not in ("compiled", "numpy"):
        raise ValueError(f"engine must be compiled or numpy, not {engine!r}")
    if hold not in ("none", "joints", "all"):
        raise ValueError(f"hold must be none, joints or all, not {hold!r}")
    nielsen = damping == "nielsen"
    h = FitHand(hand, across_max)
    wn = normal_weight
    c = np.asarray(contacts, float)
    m = np.asarray(normals_out, float)
    b, s_n = np.asarray(seed_joints).shape[:2]
    n = b * s_n
    target = np.repeat(c + standoff * m, s_n, axis=0)
    target_n = np.repeat(m, s_n, axis=0)
    pivot = target.mean(1)
    palm = np.asarray(seed_palm2obj, float).reshape(n, 4, 4)
    rot, trans = palm[:, :3, :3].copy(), palm[:, :3, 3].copy()
    surf = np.full((n, 3), hand.pad.centre_u) if seed_surface is None else \
        np.asarray(seed_surface, float).reshape(n, 3)
    x = state_from_joints(h, np.asarray(seed_joints, float).reshape(n, 8), surf)
    prune = max(1, iterations // 4) if keep < s_n else -1
    iterate = _compiled if engine == "compiled" else _numpy
    cost = iterate(h, x, rot, trans, target, target_n, pivot, b, s_n, keep, prune, iterations,
                   prune_penalty, wn, min_gain, nielsen, hold)
    seed = np.tile(np.arange(s_n), b)
    rows = np.arange(b) * s_n + cost.reshape(b, s_n).argmin(1) if best else np.arange(n)
    return _result(h, x[rows], rot[rows], trans[rows], target[rows], target_n[rows],
                   cost[rows], seed[rows])


def _kept(h, cost, x, rot, trans, b, s_n, keep, prune_penalty) -> np.ndarray:
    """(N,) bool: the ``keep`` best seeds of each hypothesis at the prune, by cost after those
    that ``prune_penalty`` ranks last (:func:`_prune_scores`), from the states of all N."""
    score = cost.reshape(b, s_n) if prune_penalty is None else _prune_scores(
        cost.reshape(b, s_n), keep,
        lambda i: prune_penalty(_palm(rot[i], trans[i]), h.joints(x[i])))
    return np.argsort(np.argsort(score, axis=1), axis=1).reshape(-1) < keep


def _numpy(h, x, rot, trans, target, target_n, pivot, b, s_n, keep, prune, iterations,
           prune_penalty, wn, min_gain, nielsen, hold) -> np.ndarray:
    """The numpy engine's iterations, every problem of the batch stepped at once, on the
    states ``x, rot, trans`` (updated in place). Returns the costs (N,)."""
    n = len(x)
    geo = geometry(h, x, rot, trans)
    res = residual(geo.pts, geo.nrm, target, target_n, wn)
    cost = (res ** 2).sum((1, 2))
    eq = normal_equations(blocks(h, geo, pivot, wn, res))
    # The problems still iterating, compacted as they drop out: their state and the normal
    # equations at it (x, rot, trans, cost above get a problem's state when it leaves).
    act = dict(idx=np.arange(n), x=x.copy(), rot=rot.copy(), trans=trans.copy(),
               cost=cost.copy(), lam=np.full(n, 1e-3), nu=np.full(n, 2.0), a=eq[0], mat=eq[1],
               target=target, target_n=target_n, pivot=pivot)

    def leave(mask):
        i = act["idx"][mask]
        x[i], rot[i], trans[i], cost[i] = (act[k][mask] for k in ("x", "rot", "trans", "cost"))

    for it in range(iterations):
        if it == prune:
            # By now the seeds' costs tell the basins apart: only the best ``keep`` seeds of
            # each hypothesis go on (the others keep their partial fits, ranked below).
            leave(slice(None))
            going = _kept(h, cost, x, rot, trans, b, s_n, keep, prune_penalty)[act["idx"]]
            act = {k: v[going] for k, v in act.items()}
        if act["idx"].size == 0:
            break
        step = lm_step(act["a"], act["mat"], act["lam"],
                       None if hold == "none" else _held(h, act["x"], act["a"], act["mat"], hold),
                       predicted=nielsen)
        if nielsen:
            step, pred = step
        x_new = act["x"].copy()
        x_new[:, 6:] += step[:, 6:]
        h.project_(x_new)
        r_step = rotvec(step[:, W])
        rot_new = r_step @ act["rot"]
        pv = act["pivot"]
        trans_new = (r_step @ (act["trans"] - pv)[..., None])[..., 0] + pv + step[:, T]
        geo = geometry(h, x_new, rot_new, trans_new)
        res = residual(geo.pts, geo.nrm, act["target"], act["target_n"], wn)
        cost_new = (res ** 2).sum((1, 2))
        ok = cost_new < act["cost"]
        if nielsen:
            # the actual decrease over the linear model's (for the step before it was clipped
            # to the bounds, and with the palm's rotation applied exactly, not linearised)
            rho = (act["cost"] - cost_new) / np.maximum(pred, 1e-300)
        # The step stays where it lowers the cost; so do the normal equations at its state,
        # formed there only (~40 % of the steps are refused).
        acc = np.flatnonzero(ok)
        if acc.size < ok.size:
            geo = Geo(*(getattr(geo, k)[acc] for k in Geo.__dataclass_fields__))
            pv, res = pv[acc], res[acc]
        eq = normal_equations(blocks(h, geo, pv, wn, res))
        for k, new in zip(("x", "rot", "trans"), (x_new, rot_new, trans_new), strict=True):
            act[k][acc] = new[acc]
        for k, new in zip(("a", "mat"), eq, strict=True):
            act[k][acc] = new
        gain = act["cost"] - cost_new
        act["cost"] = np.where(ok, cost_new, act["cost"])
        lam, act["nu"] = _damping(ok, act["lam"], act["nu"], rho if nielsen else None)
        act["lam"] = lam
        done = (act["cost"] < 1e-12) | (lam > 1e6) | (ok & (gain < min_gain * act["cost"]))
        if done.any():
            leave(done)
            act = {k: v[~done] for k, v in act.items()}
    leave(slice(None))
    return cost


def _compiled(h, x, rot, trans, target, target_n, pivot, b, s_n, keep, prune, iterations,
              prune_penalty, wn, min_gain, nielsen, hold) -> np.ndarray:
    """The compiled engine's iterations (:func:`fgs.hand.fit_kernel.iterate`) on the states
    ``x, rot, trans`` (updated in place), with the prune between its two calls as the numpy
    engine does it. Returns the costs (N,)."""
    from fgs.hand.fit_kernel import constants, iterate

    n = len(x)
    const = constants(h)
    active = np.ones(n, bool)
    cost = np.empty(n)
    lam, nu = np.full(n, 1e-3), np.full(n, 2.0)
    target, target_n, pivot = (np.ascontiguousarray(a) for a in (target, target_n, pivot))
    mode = ("none", "joints", "all").index(hold)

    def run(lo, hi, which):
        iterate(lo, hi, which, x, rot, trans, cost, lam, nu, target, target_n, pivot, *const,
                float(wn), float(min_gain), bool(nielsen), mode)

    if prune < 0 or prune >= iterations:  # as the numpy loop: no prune within the iterations
        run(0, iterations, active)
        return cost
    run(0, prune, active)
    if not active.any():
        return cost
    active &= _kept(h, cost, x, rot, trans, b, s_n, keep, prune_penalty)
    # the pruned problems keep their partial fits; the kernel recomputes the cost of the rest
    run(prune, iterations, active)
    return cost


def _damping(ok: np.ndarray, lam: np.ndarray, nu: np.ndarray,
             rho: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(lam, nu)`` after a step, per problem (N,): ``ok`` whether it was accepted.

    ``rho`` None: Marquardt's rule, λ × 0.3 after an accepted step and × 10 after a refused
    one. Else Nielsen's (1999), with ``rho`` the actual decrease over the predicted one: after
    an accepted step λ × max(1/3, 1 − (2ρ − 1)³) (less damping after a step that did as the
    model said, more after one that barely helped) and ν = 2; after a refused one λ × ν and ν
    doubles. λ stays within [10⁻⁹, 10⁹]."""
    if rho is None:
        new = np.where(ok, lam * 0.3, lam * 10.0)
    else:
        fac = np.maximum(1.0 / 3.0, 1.0 - (2.0 * np.minimum(rho, 1.0) - 1.0) ** 3)
        new = np.where(ok, lam * fac, lam * nu)
        nu = np.where(ok, 2.0, nu * 2.0)
    return np.minimum(np.maximum(new, 1e-9), 1e9), nu


def _held(h: FitHand, x: np.ndarray, a: np.ndarray, mat: np.ndarray,
          which: str = "all") -> np.ndarray:
    """(N, 19) bool: the variables at a bound whose descent direction (−Jᵀr) points out of
    it, of ``which``: ``all`` or ``joints`` (spread, proximal, extra; not the surface point's
    ``s`` and ``w``); the step holds them there (an active set) rather than letting the
    projection cut a step computed as if they could move."""
    g = np.empty(x.shape)
    g[:, :7] = a[:, :7, 7]
    g[:, OWN] = mat[..., 7]
    lo = x <= h.x_lo
    hi = x >= h.x_hi
    hi[:, EX] = x[:, EX] >= h.extra_max(x)
    held = (lo & (g > 0)) | (hi & (g < 0))
    if which == "joints":
        held[:, S.start:] = False
    return held


def _palm(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """(N,4,4) poses of rotations ``(N,3,3)`` and translations ``(N,3)``."""
    palm = np.zeros((len(rot), 4, 4))
    palm[:, :3, :3], palm[:, :3, 3], palm[:, 3, 3] = rot, trans, 1.0
    return palm


def _prune_scores(cost: np.ndarray, keep: int, penalty) -> np.ndarray:
    """(B, S) the pruning scores ``cost + 10⁶ · penalty`` of seeds with costs ``cost (B, S)``,
    as far as they decide which ``keep`` seeds of each hypothesis rank first; +inf for the
    seeds whose penalty it did not need. ``penalty(rows (k,)) -> (k,)`` (≥ 0) is asked about
    flat rows ``b * S + s``.

    A seed's score is at least its cost, so the penalties are asked about in order of cost:
    first ``2 · keep`` seeds of each hypothesis, then, for the hypotheses where the ``keep``
    lowest scores known are not all below the cost of every seed not asked about, all the rest
    (two calls: each call of the collision test costs ~1.5 ms before its first posture). The
    ``keep`` lowest scores then rank first whatever the other penalties are."""
    b, s_n = cost.shape
    order = np.argsort(cost, axis=1, kind="stable")
    score = np.full((b, s_n), np.inf)
    todo, start = np.arange(b), 0
    for stop in (min(2 * keep, s_n), s_n):
        cols = order[todo, start:stop]
        rows = (todo[:, None] * s_n + cols).reshape(-1)
        score.flat[rows] = cost.flat[rows] + 1e6 * np.asarray(penalty(rows), float)
        if stop == s_n:
            break
        kth = np.partition(score[todo], keep - 1, axis=1)[:, keep - 1]
        todo, start = todo[kth >= cost[todo, order[todo, stop]]], stop
        if not todo.size:
            break
    return score


def _result(h, x, rot, trans, target, target_n, cost, seed) -> FitResult:
    geo = geometry(h, x, rot, trans)
    pts, nrm = geo.pts, geo.nrm
    lp, ln, _, _ = h.line(x[:, S], x[:, AC])
    palm = _palm(rot, trans)
    cosang = np.clip(-np.einsum("bfi,bfi->bf", nrm, target_n), -1.0, 1.0)
    s = x[:, S]
    return FitResult(
        palm2obj=palm, joints=h.joints(x), points=pts, normals=nrm, local_points=lp,
        local_normals=ln, surface=s, across=x[:, AC], on_tip=s > h.length,
        position_error=np.linalg.norm(pts - target, axis=-1), normal_error=np.arccos(cosang),
        cost=cost, seed=seed)


def residual_reference(hand: HandModel, contacts: np.ndarray, normals_out: np.ndarray,
                       palm2obj: np.ndarray, joints: np.ndarray, surface: np.ndarray,
                       across: np.ndarray, *, normal_weight: float = 0.001 / np.radians(10.0),
                       standoff: float = 0.0005) -> np.ndarray:
    """Scalar reference of the fit's residual (18,) for ONE posture: the literal URDF chain
    (:func:`fgs.hand.kinematics.fk_reference`) and the contact line written out per finger."""
    from fgs.hand.kinematics import fk_reference

    frames = fk_reference(hand, np.asarray(joints, float))
    pad = hand.pad
    out = []
    for f, finger in enumerate(hand.fingers):
        s, w = float(surface[f]), float(across[f])
        if s <= pad.length:
            u, v, nu, nv = s, pad.offset, 0.0, 1.0
        else:
            beta = min((s - pad.length) / pad.offset, np.pi / 2)
            u, v = pad.length + pad.offset * np.sin(beta), pad.offset * np.cos(beta)
            nu, nv = np.sin(beta), np.cos(beta)
        face2obj = palm2obj @ frames[finger.distal_link] @ pad.face2link
        p = face2obj[:3, :3] @ np.array([u, v, w]) + face2obj[:3, 3]
        n = face2obj[:3, :3] @ np.array([nu, nv, 0.0])
        target = contacts[f] + standoff * normals_out[f]
        out.append(np.r_[p - target, normal_weight * (n + normals_out[f])])
    return np.concatenate(out)


__all__ = ["FitResult", "fit_hand", "residual_reference", "surface_of", "N_VARS"]
