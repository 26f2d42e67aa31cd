"""The kinematic fit's model (:mod:`fgs.hand.fit`): its 19 variables, the hand's finger chains
in the object frame, the residual and its Jacobian.

Every function is vectorised over N problems; frames are the object frame unless stated, lengths
in m, angles in rad. The Jacobian is kept in blocks (:func:`blocks`): each finger's 6 residuals
depend on the palm's 6 variables and the spread, and on its own proximal, extra, ``s`` and
``w`` only, so the other 8 of its 19 columns are zero and never stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.hand.model import HandModel

_EYE3 = np.eye(3)

#: columns of the 19 variables
W, T, SP, PR, EX, S, AC = slice(0, 3), slice(3, 6), 6, slice(7, 10), slice(10, 13), \
    slice(13, 16), slice(16, 19)
N_VARS = 19


class FitHand:
    """The constants of one hand the solver needs (indices, limits, the contact line, and each
    finger's chain to its distal link as three levels: knuckle, proximal, distal)."""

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
        self.has_spread = np.array([sp >= 0 for sp in self.spread])
        # The bounds of x (the palm's 6 columns are always 0 and unbounded; spread, proximal,
        # extra, s, w); extra's upper bound depends on the proximal angle and is applied after
        # the clip.
        self.x_lo = np.r_[np.full(6, -np.inf), self.s_lo, self.lo[self.prox], np.zeros(3),
                          np.zeros(3), np.full(3, -self.across_max)]
        self.x_hi = np.r_[np.full(6, np.inf), self.s_hi, self.hi[self.prox], np.full(3, np.inf),
                          np.full(3, self.s_max), np.full(3, self.across_max)]
        self.levels = [self._level(hand, [sp if sp >= 0 else None for sp in self.spread]),
                       self._level(hand, list(self.prox)), self._level(hand, list(self.dist))]
        # the first level's origins side by side, (3, fingers x 4): right factors of the palm
        self.first_origins = self.levels[0][0].transpose(1, 0, 2).reshape(3, 12)

    @staticmethod
    def _level(hand: HandModel, joints: list):
        """One level of the three finger chains: origins (3,3,4) in the parent link (rotation,
        translation), axes (3,3) in the child link, and the axes' z sign (3,) when
        every axis is +-z (None otherwise). A finger without a joint at this level (F3 has no
        spread) gets the identity at angle 0, which reproduces its parent frame exactly."""
        rot, trans, axis = np.tile(np.eye(3), (3, 1, 1)), np.zeros((3, 3)), np.tile(
            [0.0, 0.0, 1.0], (3, 1))
        for f, j in enumerate(joints):
            if j is not None:
                rot[f], trans[f] = hand.joints[j].origin[:3, :3], hand.joints[j].origin[:3, 3]
                axis[f] = hand.joints[j].axis
        z = np.abs(np.abs(axis[:, 2]) - 1.0) < 1e-12
        return np.concatenate([rot, trans[:, :, None]], 2), axis, \
            (np.sign(axis[:, 2]) if z.all() else None)

    def joints(self, x: np.ndarray) -> np.ndarray:
        q = np.zeros((len(x), 8))
        for j in self.hand.spread_joints:
            q[:, j] = x[:, SP]
        q[:, self.prox] = x[:, PR]
        q[:, self.dist] = self.ratio * x[:, PR] + x[:, EX]
        return q

    def project(self, x: np.ndarray) -> np.ndarray:
        """``x (N, 19)`` with the joint and surface variables clipped to their bounds (a copy)."""
        x = x.copy()
        self.project_(x)
        return x

    def project_(self, x: np.ndarray) -> None:
        """:meth:`project` in place."""
        # np.clip's value, without its per-call overhead
        np.minimum(np.maximum(x, self.x_lo, out=x), self.x_hi, out=x)
        # extra is already >= 0, so capping it is the clip to [0, extra_max]
        np.minimum(x[:, EX], self.extra_max(x), out=x[:, EX])

    def extra_max(self, x: np.ndarray) -> np.ndarray:
        """(N, 3) rad: extra's upper bound at ``x (N, 19)``, the distal limit less the coupled
        part of the proximal angle."""
        return np.maximum(self.hi[self.dist] - self.ratio * x[:, PR], 0.0)

    def line_terms(self, s: np.ndarray):
        """Face coordinates of the contact line at arc length ``s (N,3)``: ``u, v`` (m), the
        normal's ``(sin, cos) = (nu, nv)`` and ``on_face``; dp/ds is ``(nv, -nu)`` and dn/ds
        that over the offset on the tip round (0 on the face). On the face beta clips to 0, so
        (sin, cos) = (0, 1) exactly."""
        beta = np.clip((s - self.length) / self.offset, 0.0, np.pi / 2)
        on_face = s <= self.length
        sb, cb = np.sin(beta), np.cos(beta)
        u = np.where(on_face, s, self.length + self.offset * sb)
        return u, self.offset * cb, sb, cb, on_face

    def line(self, s: np.ndarray, w: np.ndarray):
        """Local (distal link frame) point, normal, dp/ds, dn/ds of surface coordinates (N,3)."""
        u, v, sb, cb, on_face = self.line_terms(s)
        z = np.zeros_like(s)
        k = np.where(on_face, 0.0, 1.0 / self.offset)
        r = self.face
        return (np.stack([u, v, w], -1) @ r.T, np.stack([sb, cb, z], -1) @ r.T,
                np.stack([cb, -sb, z], -1) @ r.T, np.stack([cb * k, -sb * k, z], -1) @ r.T)


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of ``v (..., 3)``."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def turn(b: np.ndarray, axis: np.ndarray, zsign, q: np.ndarray) -> np.ndarray:
    """``b @ rot(axis_f, q)`` for frames ``b (3,N,3,3)`` (finger-major), angles ``q (3,N)``."""
    if zsign is None:  # a general axis: Rodrigues, as fgs.hand.kinematics
        k = skew(axis)[:, None]  # (3, 1, 3, 3)
        s, c = np.sin(q)[..., None, None], np.cos(q)[..., None, None]
        return b @ (np.eye(3) + s * k + (1.0 - c) * (k @ k))
    # About +-z only the first two columns mix: elementwise, no matmul.
    ang = q * zsign[:, None]
    c, s = np.cos(ang)[..., None], np.sin(ang)[..., None]
    out = np.empty(b.shape)
    out[..., 0] = c * b[..., 0] + s * b[..., 1]
    out[..., 1] = c * b[..., 1] - s * b[..., 0]
    out[..., 2] = b[..., 2]
    return out


@dataclass(frozen=True)
class Geo:
    """The fit's geometry at N states, object frame, per finger (axis 1):
    pts, nrm (N,3,3) the surface point and its normal; dps, dns (N,3,3) their derivatives in s;
    dpw (N,3,3) the point's derivative in w; axes, origins (N,3,3,3): the finger's spread
    (F3: a placeholder), proximal and distal joint axis and origin (axis 2)."""

    pts: np.ndarray
    nrm: np.ndarray
    dps: np.ndarray
    dns: np.ndarray
    dpw: np.ndarray
    axes: np.ndarray
    origins: np.ndarray


def geometry(h: FitHand, x: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> Geo:
    """:class:`Geo` of states ``x (N,19)`` with palm2obj ``rot (N,3,3)``, ``trans (N,3)``.

    The chains start from the palm pose, so every frame comes out in the object frame (the
    links the fit never touches are not computed). They run finger-major, ``(3, N, ...)``: a
    level's origins then move all N frames of a finger in one matmul of ``(3N, 3)`` rows
    instead of N small ones (the same products, so the same bits); :class:`Geo` holds views
    with the fingers on axis 1."""
    n = len(x)
    q = (np.where(h.has_spread, x[:, SP, None], 0.0).T, x[:, PR].T,
         (h.ratio * x[:, PR] + x[:, EX]).T)
    axes, origins = [], []
    # every finger starts from the palm: the first level's origins in one matmul for all three
    moved = (rot.reshape(3 * n, 3) @ h.first_origins).reshape(n, 3, 3, 4).transpose(2, 0, 1, 3)
    t = trans
    for lv, ((_, axis, zsign), ql) in enumerate(zip(h.levels, q, strict=True)):
        t = t + moved[..., 3]  # (3, N, 3)
        r = turn(moved[..., :3], axis, zsign, ql)  # (3, N, 3, 3)
        axes.append(r[..., 2] * zsign[:, None, None] if zsign is not None else
                    (r @ axis[:, None, :, None])[..., 0])
        origins.append(t)
        if lv < 2:  # the next level's origins, (3, 3N, 3) @ (3, 3, 4): rotation and translation
            moved = (r.reshape(3, 3 * n, 3) @ h.levels[lv + 1][0]).reshape(3, n, 3, 4)
    face = (r.reshape(9 * n, 3) @ h.face).reshape(3, n, 3, 3)  # face2obj rotation per finger
    u, v, sb, cb, on_face = (a.T[..., None] for a in h.line_terms(x[:, S]))  # (3, N, 1)
    f0, f1, f2 = face[..., 0], face[..., 1], face[..., 2]
    pts = f0 * u + f1 * v + f2 * x[:, AC].T[..., None] + t
    dps = f0 * cb - f1 * sb
    fm = lambda a: a.swapaxes(0, 1)  # noqa: E731  finger-major (3,N,...) -> (N,3,...)
    return Geo(fm(pts), fm(f0 * sb + f1 * cb), fm(dps), fm(np.where(on_face, 0.0, dps / h.offset)),
               fm(f2), np.stack(axes, 2).swapaxes(0, 1), np.stack(origins, 2).swapaxes(0, 1))


def residual(pts, nrm, target, target_n, wn):
    """(N,3,6) per finger: point − target (m), wn × (normal + object normal)."""
    return np.concatenate([pts - target, wn * (nrm + target_n)], -1)


#: the finger's own variables, in the order of the blocks (columns of x per finger f: + f)
FINGER_COLS = np.array([7, 10, 13, 16])
#: rows 3-5: the palm's translation moves the point alone
_T_ROWS = np.eye(3, 6)


def blocks(h: FitHand, geo: Geo, pivot: np.ndarray, wn: float,
           res: np.ndarray | None = None) -> np.ndarray:
    """(N, 3, 12, 6): each finger's Jacobian, transposed, with its residual ``res (N,3,6)``
    (None: zeros) as row 7. The finger's 6 residuals depend on the 7 shared variables
    (rotation, translation, spread) and its own 4 (proximal, extra, s, w): rows 0–6 and 8–11
    of the block; the columns are its position and normal residuals. Every other entry of the
    18 × 19 Jacobian is zero (:func:`jacobian` assembles it).

    Written entry by entry into one array: numpy's cross products, gathers and concatenations
    over trailing axes of 2 and 3 cost several times the arithmetic at these sizes. The
    residual's row makes Jᵀr part of the normal equations' matmuls
    (:func:`fgs.hand.fit_solve.normal_equations`)."""
    n = len(geo.pts)
    out = np.empty((n, 3, 12, 6))
    out[:, :, 7] = 0.0 if res is None else res
    wnrm = wn * geo.nrm
    # The palm's rotation is about the unit axes through the pivot: e_k × v, for v = p − pivot
    # (position columns) and wn·n (normal columns).
    for v, c in ((geo.pts - pivot[:, None], 0), (wnrm, 3)):
        v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
        out[:, :, 0, c], out[:, :, 0, c + 1], out[:, :, 0, c + 2] = 0.0, -v2, v1
        out[:, :, 1, c], out[:, :, 1, c + 1], out[:, :, 1, c + 2] = v2, 0.0, -v0
        out[:, :, 2, c], out[:, :, 2, c + 1], out[:, :, 2, c + 2] = -v1, v0, 0.0
    out[:, :, 3:6] = _T_ROWS  # the palm's translation moves the point alone
    # A rotation about axis a through o moves the point by a × (p − o) and the normal by a × n
    # (joints on axis 2: spread, proximal, distal).
    lever = geo.pts[:, :, None] - geo.origins  # (N, 3, 3 joints, 3)
    a0, a1, a2 = geo.axes[..., 0], geo.axes[..., 1], geo.axes[..., 2]
    moved = np.empty((n, 3, 3, 6))
    for b, c in ((lever, 0), (wnrm[:, :, None], 3)):
        b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
        moved[..., c] = a1 * b2 - a2 * b1
        moved[..., c + 1] = a2 * b0 - a0 * b2
        moved[..., c + 2] = a0 * b1 - a1 * b0
    out[:, :, 6] = moved[:, :, 0] * h.has_spread[:, None]
    out[:, :, 8] = moved[:, :, 1] + h.ratio * moved[:, :, 2]  # distal = ratio·proximal + extra
    out[:, :, 9] = moved[:, :, 2]
    out[:, :, 10, :3], out[:, :, 10, 3:] = geo.dps, wn * geo.dns
    out[:, :, 11, :3], out[:, :, 11, 3:] = geo.dpw, 0.0
    return out


def jacobian(h: FitHand, geo: Geo, pivot: np.ndarray, wn: float) -> np.ndarray:
    """(N, 18, 19) the dense Jacobian of the residual (finger-major rows, as
    ``residual(...).reshape(N, 18)``), assembled from :func:`blocks` (the tests check it
    against finite differences)."""
    jt = blocks(h, geo, pivot, wn)
    jac = np.zeros((len(jt), 18, N_VARS))
    for f in range(3):
        jac[:, 6 * f:6 * f + 6, :7] = jt[:, f, :7].transpose(0, 2, 1)
        jac[:, 6 * f:6 * f + 6, FINGER_COLS + f] = jt[:, f, 8:].transpose(0, 2, 1)
    return jac


def state_from_joints(h: FitHand, joints: np.ndarray, surface: np.ndarray) -> np.ndarray:
    x = np.zeros((len(joints), N_VARS))
    x[:, SP] = joints[:, h.hand.spread_joints[0]]
    x[:, PR] = joints[:, h.prox]
    x[:, EX] = joints[:, h.dist] - h.ratio * joints[:, h.prox]
    x[:, S] = surface
    return h.project(x)


def rotvec(w: np.ndarray) -> np.ndarray:
    """(N,3,3) rotations of rotation vectors ``w (N,3)`` (Rodrigues, safe at 0)."""
    th = np.linalg.norm(w, axis=1)
    k = skew(w / np.maximum(th, 1e-300)[:, None])
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return _EYE3 + s * k + (1 - c) * (k @ k)


