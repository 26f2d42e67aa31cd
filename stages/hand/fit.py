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
o)``), every problem of the batch stepped at once; the step is accepted where it lowers the
problem's cost. Converged and stalled problems drop out, and after a quarter of the iterations
only each hypothesis' ``keep`` best seeds go on. :func:`residual_reference` is the scalar
cross-check of the residual (the Jacobian is checked against its finite differences in the
tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.hand.kinematics import chain
from fgs.hand.model import HandModel

#: columns of the 19 variables
_W, _T, _SP, _PR, _EX, _S, _AC = slice(0, 3), slice(3, 6), 6, slice(7, 10), slice(10, 13), \
    slice(13, 16), slice(16, 19)
N_VARS = 19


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


class _Hand:
    """The constants of one hand the solver needs (indices, limits, the contact line)."""

    def __init__(self, hand: HandModel, across_max: float) -> None:
        self.hand = hand
        f = hand.fingers
        self.prox = np.array([x.proximal for x in f])
        self.dist = np.array([x.distal for x in f])
        self.spread = [x.spread for x in f]
        self.dlink = np.array([x.distal_link for x in f])
        self.ratio = hand.distal_ratio
        self.lo, self.hi = hand.lower, hand.upper
        sj = hand.spread_joints[0]
        self.s_lo, self.s_hi = self.lo[sj], self.hi[sj]
        pad = hand.pad
        self.length, self.offset = pad.length, pad.offset
        self.s_max = pad.length + pad.offset * np.pi / 2
        self.across_max = min(float(across_max), pad.width / 2)
        self.face = pad.face2link[:3, :3]
        # Each joint's child link: the joint's frame (URDF: child frame = joint frame at q).
        self.child = np.array([j.child for j in hand.joints])
        self.axis = np.array([j.axis for j in hand.joints])
        # Per finger (spread or, without one, the proximal joint as a placeholder; proximal;
        # distal): the joints its contact point moves with, and which fingers spread.
        self.has_spread = np.array([sp >= 0 for sp in self.spread])
        self.fjoints = np.array([[sp if sp >= 0 else pr, pr, di] for sp, pr, di in
                                 zip(self.spread, self.prox, self.dist, strict=True)])

    def joints(self, x: np.ndarray) -> np.ndarray:
        q = np.zeros((len(x), 8))
        for j in self.hand.spread_joints:
            q[:, j] = x[:, _SP]
        q[:, self.prox] = x[:, _PR]
        q[:, self.dist] = self.ratio * x[:, _PR] + x[:, _EX]
        return q

    def project(self, x: np.ndarray) -> np.ndarray:
        x = x.copy()
        x[:, _SP] = np.clip(x[:, _SP], self.s_lo, self.s_hi)
        x[:, _PR] = np.clip(x[:, _PR], self.lo[self.prox], self.hi[self.prox])
        ex_hi = np.maximum(self.hi[self.dist] - self.ratio * x[:, _PR], 0.0)
        x[:, _EX] = np.clip(x[:, _EX], 0.0, ex_hi)
        x[:, _S] = np.clip(x[:, _S], 0.0, self.s_max)
        x[:, _AC] = np.clip(x[:, _AC], -self.across_max, self.across_max)
        return x

    def line(self, s: np.ndarray, w: np.ndarray):
        """Local (distal link frame) point, normal, dp/ds, dn/ds of surface coordinates (N,3)."""
        beta = np.clip((s - self.length) / self.offset, 0.0, np.pi / 2)
        on_face = s <= self.length
        sb, cb = np.sin(beta), np.cos(beta)
        z, o = np.zeros_like(s), np.ones_like(s)
        u = np.where(on_face, s, self.length + self.offset * sb)
        v = np.where(on_face, self.offset, self.offset * cb)
        p = np.stack([u, v, w], -1)
        n = np.stack([np.where(on_face, z, sb), np.where(on_face, o, cb), z], -1)
        dp = np.stack([np.where(on_face, o, cb), np.where(on_face, z, -sb), z], -1)
        dn = np.stack([np.where(on_face, z, cb), np.where(on_face, z, -sb), z], -1) / self.offset
        r = self.face
        return p @ r.T, n @ r.T, dp @ r.T, dn @ r.T


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of ``v (..., 3)``."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def _geometry(h: _Hand, x: np.ndarray, rot: np.ndarray, trans: np.ndarray):
    """Finger points/normals (object frame) and the pieces of the Jacobian at state ``x``."""
    q = h.joints(x)
    rots, tr = chain(h.hand, q)  # (n_links, N, 3, 3), (n_links, N, 3), palm frame
    lp, ln, ldp, ldn = h.line(x[:, _S], x[:, _AC])  # (N, 3, 3) link frame per finger
    rl = rots[h.dlink].transpose(1, 0, 2, 3)  # (N, 3 fingers, 3, 3) distal link2palm
    tl = tr[h.dlink].transpose(1, 0, 2)
    ro = rot[:, None] @ rl  # distal link -> object
    loc = ro @ np.stack([lp, ln, ldp, ldn], -1)  # (N, 3, 3, 4): the four vectors, object frame
    pts = loc[..., 0] + (rot[:, None] @ tl[..., None])[..., 0] + trans[:, None]
    nrm, dps, dns = loc[..., 1], loc[..., 2], loc[..., 3]
    dpw = ro[..., :, 2]
    # Joint axes and origins in the object frame: (N, 8, 3).
    ax = (rot[:, None] @ (rots[h.child] @ h.axis[:, None, :, None]).transpose(1, 0, 2, 3))[..., 0]
    org = (rot[:, None] @ tr[h.child].transpose(1, 0, 2)[..., None])[..., 0] + trans[:, None]
    return pts, nrm, dps, dns, dpw, ax, org, lp, ln


def _residual(pts, nrm, target, target_n, wn):
    return np.concatenate([pts - target, wn * (nrm + target_n)], -1).reshape(len(pts), 18)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis (broadcast), without np.cross's axis handling."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


def _jacobian(h: _Hand, geo, pivot: np.ndarray, wn: float) -> np.ndarray:
    pts, nrm, dps, dns, dpw, ax, org, _, _ = geo
    n = len(pts)
    jp = np.zeros((n, 3, 3, N_VARS))  # (N, finger, xyz, var)
    jn = np.zeros((n, 3, 3, N_VARS))
    jp[..., _W] = -_skew(pts - pivot[:, None])
    jp[..., _T] = np.eye(3)
    jn[..., _W] = -_skew(nrm)
    # Every finger's spread, proximal and distal joint at once: (N, finger, joint, xyz).
    a, o = ax[:, h.fjoints], org[:, h.fjoints]
    cp = _cross(a, pts[:, :, None] - o)
    cn = _cross(a, nrm[:, :, None])
    for f in range(3):
        if h.has_spread[f]:
            jp[:, f, :, _SP], jn[:, f, :, _SP] = cp[:, f, 0], cn[:, f, 0]
        jp[:, f, :, 7 + f] = cp[:, f, 1] + h.ratio * cp[:, f, 2]
        jn[:, f, :, 7 + f] = cn[:, f, 1] + h.ratio * cn[:, f, 2]
        jp[:, f, :, 10 + f], jn[:, f, :, 10 + f] = cp[:, f, 2], cn[:, f, 2]
        jp[:, f, :, 13 + f], jn[:, f, :, 13 + f] = dps[:, f], dns[:, f]
        jp[:, f, :, 16 + f] = dpw[:, f]
    return np.concatenate([jp, wn * jn], 2).reshape(n, 18, N_VARS)


def _state_from_joints(h: _Hand, joints: np.ndarray, surface: np.ndarray) -> np.ndarray:
    x = np.zeros((len(joints), N_VARS))
    x[:, _SP] = joints[:, h.hand.spread_joints[0]]
    x[:, _PR] = joints[:, h.prox]
    x[:, _EX] = joints[:, h.dist] - h.ratio * joints[:, h.prox]
    x[:, _S] = surface
    return h.project(x)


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
) -> FitResult:
    """Fit the hand to B contact sets from S seeds each; the best seed's fit is returned (with
    ``best=False`` every seed's, hypothesis-major: row ``b * S + s``).

    contacts      : (B, 3, 3) float64, m, object frame, finger order F1, F2, F3
    normals_out   : (B, 3, 3) float64, unit, outward object normals at the contacts
    seed_palm2obj : (B, S, 4, 4) float64 initial palm poses
    seed_joints   : (B, S, 8) float64 rad initial joints (made drive-reachable by projection)
    seed_surface  : (B, S, 3) float64 m initial ``s`` per finger (None: the pad centre)
    keep          : after a quarter of the iterations only the ``keep`` best seeds of each
                    hypothesis are iterated further: lowest cost, after those that
                    ``prune_penalty(palm2obj (n,4,4), joints (n,8)) -> (n,)`` (> 0: worse, e.g. a
                    posture already deep in the object) ranks last
    """
    h = _Hand(hand, across_max)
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
    x = _state_from_joints(h, np.asarray(seed_joints, float).reshape(n, 8), surf)
    geo = _geometry(h, x, rot, trans)
    res = _residual(geo[0], geo[1], target, target_n, normal_weight)
    cost = (res ** 2).sum(1)
    lam = np.full(n, 1e-3)
    eye = np.eye(N_VARS)
    geo = [np.array(a) for a in geo]
    act = np.arange(n)  # problems still iterating: converged or stalled ones drop out
    prune = max(1, iterations // 4) if keep < s_n else -1
    for it in range(iterations):
        if it == prune:
            # By now the seeds' costs tell the basins apart: only the best ``keep`` seeds of
            # each hypothesis go on (the others keep their partial fits, ranked below).
            score = cost.copy()
            if prune_penalty is not None:
                palm_now = np.zeros((n, 4, 4))
                palm_now[:, :3, :3], palm_now[:, :3, 3], palm_now[:, 3, 3] = rot, trans, 1.0
                score = score + 1e6 * np.asarray(prune_penalty(palm_now, h.joints(x)), float)
            rank = np.argsort(np.argsort(score.reshape(b, s_n), axis=1), axis=1).reshape(-1)
            act = act[rank[act] < keep]
        if act.size == 0:
            break
        jac = _jacobian(h, tuple(a[act] for a in geo), pivot[act], normal_weight)
        jt = jac.transpose(0, 2, 1)
        jtj = jt @ jac
        g = (jt @ res[act][..., None])[..., 0]
        diag = np.einsum("nii->ni", jtj).copy()
        # Isotropic damping of the rotation and translation blocks keeps the fit equivariant
        # under a rigid motion of the object (Marquardt's per-axis scaling would not be).
        diag[:, _W] = diag[:, _W].mean(1, keepdims=True)
        diag[:, _T] = diag[:, _T].mean(1, keepdims=True)
        a = jtj + lam[act, None, None] * (diag[:, :, None] * eye + 1e-9 * eye)
        step = -np.linalg.solve(a, g[..., None])[..., 0]
        x_new = h.project(x[act] + np.concatenate([np.zeros((len(act), 6)), step[:, 6:]], 1))
        r_step = _rotvec(step[:, _W])
        rot_new = r_step @ rot[act]
        trans_new = (r_step @ (trans[act] - pivot[act])[..., None])[..., 0] + pivot[act] \
            + step[:, _T]
        geo_new = _geometry(h, x_new, rot_new, trans_new)
        res_new = _residual(geo_new[0], geo_new[1], target[act], target_n[act], normal_weight)
        cost_new = (res_new ** 2).sum(1)
        ok = cost_new < cost[act]
        upd = act[ok]
        x[upd], rot[upd], trans[upd], res[upd] = x_new[ok], rot_new[ok], trans_new[ok], res_new[ok]
        for whole, part in zip(geo, geo_new, strict=True):
            whole[upd] = part[ok]
        gain = cost[act] - cost_new
        cost[upd] = cost_new[ok]
        lam[act] = np.clip(np.where(ok, lam[act] * 0.3, lam[act] * 10.0), 1e-9, 1e9)
        done = (cost[act] < 1e-12) | (lam[act] > 1e6) | (ok & (gain < 1e-6 * cost[act]))
        act = act[~done]
    fits = _result(h, x, rot, trans, tuple(geo), target, target_n, cost, np.tile(np.arange(s_n), b))
    if not best:
        return fits
    return fits.take(np.arange(b) * s_n + cost.reshape(b, s_n).argmin(1))


def _rotvec(w: np.ndarray) -> np.ndarray:
    """(N,3,3) rotations of rotation vectors ``w (N,3)`` (Rodrigues, safe at 0)."""
    th = np.linalg.norm(w, axis=1)
    k = _skew(w / np.maximum(th, 1e-300)[:, None])
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def _result(h, x, rot, trans, geo, target, target_n, cost, seed) -> FitResult:
    pts, nrm, *_, lp, ln = geo
    palm = np.zeros((len(x), 4, 4))
    palm[:, :3, :3], palm[:, :3, 3], palm[:, 3, 3] = rot, trans, 1.0
    cosang = np.clip(-np.einsum("bfi,bfi->bf", nrm, target_n), -1.0, 1.0)
    s = x[:, _S]
    return FitResult(
        palm2obj=palm, joints=h.joints(x), points=pts, normals=nrm, local_points=lp,
        local_normals=ln, surface=s, across=x[:, _AC], on_tip=s > h.length,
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
