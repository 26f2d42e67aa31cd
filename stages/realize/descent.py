"""Step 4 of realization: descent on palm pose and joints onto the synthesized contacts (§IV-D).

Variables ``x (13,)``: a palm twist about the centroid of the synthesized contacts (rotation
vector (3) scaled by ``LEVER`` m, translation (3) m, both in the object frame) and the hand's 7
actuated joint values (spread; proximal F1..F3; distal F1..F3) scaled by ``LEVER``, so every
coordinate is roughly "metres moved at the fingertip".

Objective (m^2), from the simulator's closest points: ``sum_i |c_i - s_i|^2`` (c_i = the
simulated contact of pad i, :func:`fgs.realize.contacts.simulated_contacts`, s_i the synthesized contact)
``+ W * [sum_i max(d_i - tol/2, 0)^2 + sum_i min(d_i, 0)^2 + sum_links max(2 tol - d_l, 0)^2]``
(each pad touching without penetrating: d_i the pad link's signed distance, or its nearest face
probe's when the link is farther than 2 tol; non-pad links kept clear).

The gradient is computed numerically, as in the paper, but from the hand's numpy forward
kinematics rather than by re-querying the simulator 13 times: the material points of the hand at
the simulated contacts (and at the closest points of links violating the clearance) are
differentiated by forward differences of FK, contact errors projected on the contact's tangent
plane (a pad slides over the surface), distances along the contact normal. These residuals give
a damped Gauss-Newton direction; the step along it is accepted only if the simulator's
objective decreases (else halved, up to 8 times and while it moves some coordinate at least
:data:`MIN_MOVE`; doubled after success up to 1). The error
recorded per iteration is the mean |c_i - s_i| (paper Fig. 13 right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.geometry.transforms import make_transform, rot_axis_angle
from fgs.realize.config import RealizeConfig
from fgs.realize.contacts import FLUSH_PROBES, patch_contacts
from fgs.realize.handspec import HandSpec

#: metres per radian used to scale angles into the common unit
LEVER = 0.1
#: weight of the touch / penetration / clearance penalties: 1 mm of violation costs as
#: much as 10 mm of contact error
PENALTY = 100.0
#: descent stops when over STALL_ITERS iterations the error improved by less than STALL_GAIN m
#: (constraints met) or the objective by less than STALL_RATIO of itself
STALL_ITERS, STALL_GAIN, STALL_RATIO = 4, 2e-4, 0.01
#: contact error and gap charged to a pad that has left the object (m)
LOST = 0.1
#: FK finite-difference step of the Jacobians (m at the fingertip)
H = 1e-5
#: Levenberg damping of the Gauss-Newton steps (m^2)
DAMPING = 1e-8
#: trust region (m at the fingertip) of a hand that already touches without penetrating: a
#: line-search trial from such a state moving any coordinate farther is skipped (it still
#: counts as one of the 8 halvings), not sent to the simulator. There the descent only refines
#: the contacts, yet its Gauss-Newton direction can be metres long. Measured over the
#: catalogue's 12 spaces, 20 runs each (2 470 objective calls): no step from such a state that
#: was accepted moved more than 23.5 mm, and 720 rejected trials from one moved more than 40 mm.
#: From any other state (a pad off the object, a link inside it) a far move may be the rescue
#: and is tried (a synthetic sphere grasp takes one of 47 mm)
MAX_MOVE = 0.04
#: the line search gives up on a direction once its trial would move no coordinate farther
#: than this (m at the fingertip): such a step cannot bring a contact closer by more, a fifth
#: of the default descent_tolerance. Measured over 40 runs each of cup r2, bunny r1 and plane
#: r1: 17-21 % of the line search's trials were below it, and the accepted ones among them
#: improved the contact error by 52 um at most
MIN_MOVE = 1e-4


def actuated(spec: HandSpec, joints: np.ndarray) -> np.ndarray:
    """(7,) spread, proximal F1..F3, distal F1..F3 from a joint vector (8,)."""
    s = joints[spec.spread[0]] if spec.spread else 0.0
    return np.concatenate([[s], [joints[f.proximal] for f in spec.fingers],
                           [joints[f.distal] for f in spec.fingers]])


def joints_from(spec: HandSpec, a: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Joint vector (8,) from the 7 actuated values, within limits and the TorqueSwitch law."""
    q = np.asarray(template, dtype=float).copy()
    for j in spec.spread:
        q[j] = a[0]
    n = len(spec.fingers)
    for i, f in enumerate(spec.fingers):
        q[f.proximal] = a[1 + i]
        q[f.distal] = a[1 + n + i]
    q = spec.clip(q)
    for f in spec.fingers:
        q[f.distal] = max(q[f.distal], min(spec.coupling * q[f.proximal], spec.upper[f.distal]))
    return q


def joints_from_batch(spec: HandSpec, a: np.ndarray, template: np.ndarray) -> np.ndarray:
    """:func:`joints_from` of every row of ``a (k, 7)``: joints (k, 8)."""
    k = len(a)
    q = np.tile(np.asarray(template, dtype=float), (k, 1))
    for j in spec.spread:
        q[:, j] = a[:, 0]
    n = len(spec.fingers)
    for i, f in enumerate(spec.fingers):
        q[:, f.proximal] = a[:, 1 + i]
        q[:, f.distal] = a[:, 1 + n + i]
    q = np.clip(q, spec.lower, spec.upper)
    if len(spec.spread) > 1:
        q[:, list(spec.spread)] = q[:, spec.spread[:1]]
    for f in spec.fingers:
        q[:, f.distal] = np.maximum(q[:, f.distal], np.minimum(spec.coupling * q[:, f.proximal],
                                                               spec.upper[f.distal]))
    return q


class _Objective:
    def __init__(self, world, spec, palm0, q0, targets, cfg, local_points=None,
                 target_normals=None):
        self.world, self.spec, self.cfg = world, spec, cfg
        self.palm0, self.q0 = palm0, q0
        self.targets = targets
        #: (3,3) m, each finger's sampled contact point in its pad link's frame, or None
        self.local = None if local_points is None else np.asarray(local_points, dtype=float)
        #: (3,3) outward object normals at the targets (None: unknown; the prior is then 3-D)
        self.target_n = None if target_normals is None else np.asarray(target_normals, float)
        self.w_sampled = float(cfg.sampled_weight)
        self.centre = targets.mean(0)
        self.pad_rows = [world.link_index(n) for n in spec.pad_links]
        self.tol = cfg.contact_distance
        if spec.fk is None:
            raise ValueError("the descent needs the hand's forward kinematics (HandSpec.fk)")
        self.fk_rows = [spec.link_names.index(n) for n in world.link_names]

    def state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rv = x[:3] / LEVER
        angle = float(np.linalg.norm(rv))
        rot = np.eye(3) if angle < 1e-12 else rot_axis_angle(rv / angle, np.asarray(angle))
        c = self.centre
        twist = make_transform(rot, c + x[3:6] - rot @ c)
        palm = twist @ self.palm0
        q = joints_from(self.spec, actuated(self.spec, self.q0) + x[6:] / LEVER, self.q0)
        return palm, q

    def __call__(self, x: np.ndarray) -> _Eval:
        """The objective at ``x`` and what its linearisation needs."""
        palm, q = self.state(x)
        w = self.world
        w.set_state(palm, q)
        near = w.distances(2 * self.tol)
        c_patch, _, flush, nearest = patch_contacts(w, self.spec, self.pad_rows, self.tol)
        pad_frames = w.link_frames(self.pad_rows)
        pad_n = np.einsum("kij,kj->ki", pad_frames[:, :3, :3], self.spec.pad_normals)
        pad_c = np.einsum("kij,kj->ki", pad_frames[:, :3, :3], self.spec.pad_centres) \
            + pad_frames[:, :3, 3]
        rows = self.pad_rows
        touch = near.on_object[rows]
        point = (flush < FLUSH_PROBES) & np.isfinite(touch).all(1)
        cp = np.where(point[:, None], touch, c_patch)
        lost = ~np.isfinite(cp).all(1)
        dp = near.distance[rows]
        # Beyond the link query's reach the nearest face probe measures the pad's gap.
        gap = np.where(np.isfinite(dp), dp, np.where(np.isfinite(nearest), nearest, LOST))
        # outward object normal at the contact: pybullet's for a point touch, else the pad's
        normal = np.where((point & np.isfinite(near.normal[rows]).all(1))[:, None],
                          near.normal[rows], -pad_n)
        # the hand's material point at the contact (it moves with the pad link)
        material = np.where(point[:, None], near.on_link[rows],
                            np.nan_to_num(cp) + np.maximum(gap, 0.0)[:, None] * normal)
        material[lost] = pad_c[lost]
        err_vec = np.where(lost[:, None], pad_c - self.targets, cp - self.targets)
        err = np.where(lost, LOST, np.linalg.norm(err_vec, axis=1))
        prior = self._prior(pad_frames) if self.local is not None else _NO_PRIOR
        f = float((err**2).sum())
        others = np.array([r for r in range(len(near.distance)) if r not in rows], dtype=int)
        clear = np.maximum(2 * self.tol - near.distance[others], 0.0)
        active = others[clear > 0]
        # touching (gap <= tol/2), not penetrating, non-pad links clear
        g_res = np.where(gap > 0.5 * self.tol, gap - 0.5 * self.tol, np.minimum(gap, 0.0))
        penalty = float((g_res**2).sum() + (clear**2).sum())
        f += float((prior.res**2).sum())
        done = bool((gap <= self.tol).all() and (gap >= -1e-4).all() and not active.size)
        return _Eval(f + PENALTY * penalty, float(err.mean()), done, err_vec, normal, material,
                     lost, g_res, active, near.on_link[active], near.normal[active],
                     clear[clear > 0], prior)

    def _prior(self, pad_frames: np.ndarray) -> _Prior:
        """Residuals pulling each reach sample's finger point onto its synthesized contact,
        tangentially (the touch constraint handles the normal direction), weight
        ``cfg.sampled_weight``."""
        rot, org = pad_frames[:, :3, :3], pad_frames[:, :3, 3]
        sampled = np.einsum("kij,kj->ki", rot, self.local) + org
        d = sampled - self.targets
        if self.target_n is not None:
            d = d - np.einsum("ki,ki->k", d, self.target_n)[:, None] * self.target_n
        n = len(sampled)
        return _Prior(self.w_sampled * d, sampled, np.full(n, self.w_sampled), np.arange(n))

    def states(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`state` of every row of ``xs (k, 13)``: palms (k,4,4), joints (k,8), value for
        value the same (the tests compare them)."""
        rv = xs[:, :3] / LEVER
        # one norm per row, as state() takes it (a batched reduction may round differently)
        angle = np.array([np.linalg.norm(r) for r in rv])
        small = angle < 1e-12
        safe = np.where(small, 1.0, angle)
        rot = rot_axis_angle(np.where(small[:, None], 1.0, rv / safe[:, None]), safe)
        rot[small] = np.eye(3)
        c = self.centre
        twist = make_transform(rot, c + xs[:, 3:6] - rot @ c)
        palms = twist @ self.palm0
        q = joints_from_batch(self.spec, actuated(self.spec, self.q0) + xs[:, 6:] / LEVER,
                              self.q0)
        return palms, q

    def velocities(self, x: np.ndarray, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``(n, 3, 13)``: d(point)/dx of world points attached to links ``rows`` (FK, forward
        differences of step H in every variable; the pybullet state is not touched)."""
        xs = x[None, :] + np.vstack([np.zeros(13), H * np.eye(13)])
        palms, q = self.states(xs)
        frames = palms[:, None] @ self.spec.fk(q)[:, self.fk_rows]  # (14, n_links, 4, 4)
        sel = frames[:, rows]  # (14, n, 4, 4)
        f0 = sel[0]
        local = np.einsum("nji,nj->ni", f0[:, :3, :3], points - f0[:, :3, 3])
        moved = np.einsum("knij,nj->kni", sel[..., :3, :3], local) + sel[..., :3, 3]
        return np.moveaxis((moved[1:] - moved[0]) / H, 0, -1)


@dataclass(frozen=True)
class _Eval:
    f: float
    error: float
    done: bool
    err_vec: np.ndarray
    normal: np.ndarray
    material: np.ndarray
    lost: np.ndarray
    gap_res: np.ndarray
    active: np.ndarray
    active_points: np.ndarray
    active_normals: np.ndarray
    active_clear: np.ndarray
    prior: _Prior


@dataclass(frozen=True)
class _Prior:
    """Extra residuals ``res (m,3)`` of the sampled-contact model; residual j's Jacobian is
    ``w_j * v(points_j)``, v the velocity of a point fixed to pad ``pad_j``."""

    res: np.ndarray
    points: np.ndarray
    w: np.ndarray
    pad: np.ndarray


_NO_PRIOR = _Prior(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, int))


def _step(obj: _Objective, x: np.ndarray, ev: _Eval) -> np.ndarray:
    """Gauss-Newton direction for the objective's residuals, linearised with FK Jacobians."""
    n_pads = len(obj.pad_rows)
    pr = ev.prior
    m = len(pr.res)
    pad_rows = np.asarray(obj.pad_rows, dtype=int)
    rows = np.concatenate([pad_rows, np.asarray(ev.active, dtype=int), pad_rows[pr.pad]])
    pts = np.vstack([ev.material, ev.active_points, pr.points])
    vel = obj.velocities(x, rows, pts)
    sw = np.sqrt(PENALTY)
    res, jac = [], []
    base = n_pads + len(ev.active)
    for j in range(m):
        res.append(pr.res[j])
        jac.append(pr.w[j] * vel[base + j])
    for i in range(n_pads):
        n = ev.normal[i]
        proj = np.eye(3) if ev.lost[i] else np.eye(3) - np.outer(n, n)
        res.append(proj @ ev.err_vec[i])
        jac.append(proj @ vel[i])
        res.append([sw * ev.gap_res[i]])
        jac.append(sw * (n @ vel[i])[None] * (ev.gap_res[i] != 0))
    for j in range(len(ev.active)):
        k = n_pads + j
        res.append([sw * ev.active_clear[j]])
        jac.append(-sw * (ev.active_normals[j] @ vel[k])[None])
    r = np.concatenate([np.ravel(a) for a in res])
    jm = np.vstack(jac)
    return -np.linalg.solve(jm.T @ jm + DAMPING * np.eye(13), jm.T @ r)


def descend(world, spec: HandSpec, palm0: np.ndarray, q0: np.ndarray, targets: np.ndarray,
            cfg: RealizeConfig, local_points: np.ndarray | None = None,
            target_normals: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the descent; returns (palm2obj (4,4), joints (8,), error per iteration (n+1,) m).

    ``local_points`` (3,3) m, pad-link frames: the finger points meant to touch (the reach
    sample's). With them the objective gains ``sampled_weight^2 * |P_i - s_i|_t^2`` (P_i the
    finger point in the object frame, ``_t`` its part tangent to ``target_normals`` (3,3),
    outward). The recorded error is always the realized contacts' mean ``|c_i - s_i|``.
    """
    obj = _Objective(world, spec, palm0, q0, targets, cfg, local_points, target_normals)
    x = np.zeros(13)
    ev = obj(x)
    trace = [ev.error]
    fs = [ev.f]
    step = cfg.descent_step
    for _ in range(cfg.descent_iters):
        if ev.error < cfg.descent_tolerance and ev.done:
            break
        d = _step(obj, x, ev)
        improved = False
        reach = float(np.abs(d).max())
        for _ in range(8):
            if step * reach < MIN_MOVE:
                break
            if ev.done and step * reach > MAX_MOVE:
                step *= 0.5
                continue
            cand = obj(x + step * d)
            if cand.f < ev.f:
                x, ev = x + step * d, cand
                step = min(1.0, 2.0 * step)
                improved = True
                break
            step *= 0.5
        trace.append(ev.error)
        fs.append(ev.f)
        if not improved:
            break
        # Stalled: over the last STALL_ITERS iterations the error fell by less than STALL_GAIN
        # (constraints met) or the objective by less than STALL_RATIO of itself.
        if len(trace) > STALL_ITERS:
            if ev.done and trace[-STALL_ITERS - 1] - ev.error < STALL_GAIN:
                break
            if fs[-STALL_ITERS - 1] - ev.f < STALL_RATIO * ev.f:
                break
    palm, q = obj.state(x)
    return palm, q, np.asarray(trace)
