"""Step 4 of realization: numerical gradient descent on palm pose and joints (paper §IV-D).

Variables ``x (13,)``: a palm twist about the centroid of the synthesized contacts (rotation
vector (3) scaled by ``LEVER`` m, translation (3) m, both in the object frame) and the hand's 7
actuated joint values (spread; proximal F1..F3; distal F1..F3) scaled by ``LEVER``, so every
coordinate is roughly "metres moved at the fingertip" and one step size fits all.

Objective (m^2), from the simulator's closest points: ``sum_i |c_i - s_i|^2`` (c_i = the
simulated contact of pad i, :func:`simulated_contacts`, s_i the synthesized contact)
``+ W * [sum_i max(d_i - tol/2, 0)^2 + sum_i min(d_i, 0)^2 + sum_links max(2 tol - d_l, 0)^2]``
(each pad touching without penetrating: d_i the pad link's signed distance, or its nearest face
probe's when the link is farther than 2 tol; non-pad links kept clear). The gradient is a forward
difference; a step that does not decrease the objective is halved (backtracking). The error
recorded per iteration is the mean |c_i - s_i| (paper Fig. 13 right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.geometry.transforms import make_transform, rot_axis_angle
from fgs.realize.config import RealizeConfig
from fgs.realize.handspec import HandSpec

#: metres per radian used to scale angles into the common unit
LEVER = 0.1
#: weight of the touch / penetration / clearance penalties: 1 mm of violation costs as
#: much as 10 mm of contact error
PENALTY = 100.0
#: descent stops when the error improved by less than STALL_GAIN m over STALL_ITERS iterations
STALL_ITERS, STALL_GAIN = 4, 2e-4
#: pad-face probes are projected onto the object up to this far (m)
PAD_REACH = 0.01
#: contact error and gap charged to a pad that has left the object (m)
LOST = 0.1
#: a pad face with at least this many probes on the surface lies flush (a patch contact)
FLUSH_PROBES = 3


@dataclass(frozen=True)
class StateEval:
    """contacts (3,3) m: the object point closest to each pad centre when the pad touches (NaN
    if not); pad_distance (3,) m signed (pad link to object); touching: link names within
    ``contact_distance``; max_penetration m >= 0."""

    contacts: np.ndarray
    pad_distance: np.ndarray
    touching: tuple[str, ...]
    max_penetration: float


def pad_centres(world, spec: HandSpec, pad_rows: list[int]) -> np.ndarray:
    """(3,3) pad centres in the object frame at the world's current state."""
    frames = world.link_frames(pad_rows)
    return np.einsum("kij,kj->ki", frames[:, :3, :3], spec.pad_centres) + frames[:, :3, 3]


def patch_contacts(world, spec: HandSpec, pad_rows: list[int], sigma: float):
    """Where each pad's face touches: ``(contacts (3,3) m, weight (3,), flush (3,) int,
    nearest (3,) m)``.

    Every probe point of the pad face (``spec.pad_grid``) is projected onto the object; the
    contact is the mean of those projections weighted by ``exp(-((distance - nearest) /
    sigma)^2)`` (``nearest`` = the pad's smallest probe distance, so a pad hovering within the
    contact distance counts like one resting), so a flat pad on a face gives the centre of the
    patch and a tilted pad the middle of its touching edge. ``weight`` = sum of the weights (0:
    no part of the face is near), ``flush`` = probes within ``sigma / 2`` of the nearest one
    (several: the face lies on the surface over an area), ``nearest`` the smallest probe
    distance (inf when no probe is within :data:`PAD_REACH`).
    """
    frames = world.link_frames(pad_rows)
    m = len(spec.pad_grid)
    probes = np.einsum("kij,mj->kmi", frames[:, :3, :3], spec.pad_grid) + frames[:, None, :3, 3]
    dist, near = world.surface_points(probes.reshape(-1, 3), PAD_REACH)
    dist = dist.reshape(len(pad_rows), m)
    near = np.nan_to_num(near.reshape(len(pad_rows), m, 3))
    finite = np.isfinite(dist)
    nearest = np.where(finite, dist, np.inf).min(1, keepdims=True)
    rel = np.where(finite, dist - np.where(np.isfinite(nearest), nearest, 0.0), np.inf)
    w = np.exp(-((rel / sigma) ** 2))
    total = w.sum(1)
    c = np.einsum("km,kmi->ki", w, near) / np.where(total > 0, total, 1.0)[:, None]
    c[total <= 1e-12] = np.nan
    return c, total, (rel <= 0.5 * sigma).sum(1), nearest[:, 0]


def simulated_contacts(world, spec: HandSpec, pad_rows: list[int], links, tol: float):
    """(3,3) realized contact of each pad, object frame (NaN where unknown).

    The patch contact (:func:`patch_contacts`) when the pad face lies flush on the surface
    (at least :data:`FLUSH_PROBES` face probes within tol/2 of it); for a point-like touch — a
    curved surface, a corner, the tip round — the exact point where the pad link is closest
    to the object (a mean of probes would be biased towards the pad centre there).
    """
    c, _, flush, _ = patch_contacts(world, spec, pad_rows, tol)
    touch_pt = links.on_object[pad_rows]
    use_patch = (flush >= FLUSH_PROBES) | ~np.isfinite(touch_pt).all(1)
    return np.where(use_patch[:, None], c, touch_pt)


def evaluate_state(world, spec: HandSpec, palm2obj, joints, cfg: RealizeConfig) -> StateEval:
    """Contacts, touching links and penetration of the hand at one state."""
    world.set_state(palm2obj, joints)
    d = world.distances(cfg.contact_distance)
    pad_rows = [world.link_index(n) for n in spec.pad_links]
    sim_c = simulated_contacts(world, spec, pad_rows, d, cfg.contact_distance)
    touch = d.distance[pad_rows] <= cfg.contact_distance
    contacts = np.where(touch[:, None], sim_c, np.nan)
    touching = tuple(world.link_names[r] for r in np.flatnonzero(d.distance <= cfg.contact_distance))
    finite = d.distance[np.isfinite(d.distance)]
    pen = float(max(0.0, -finite.min())) if finite.size else 0.0
    return StateEval(contacts, d.distance[pad_rows], touching, pen)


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


class _Objective:
    def __init__(self, world, spec, palm0, q0, targets, cfg):
        self.world, self.spec, self.cfg = world, spec, cfg
        self.palm0, self.q0 = palm0, q0
        self.targets = targets
        self.centre = targets.mean(0)
        self.pad_rows = [world.link_index(n) for n in spec.pad_links]
        self.tol = cfg.contact_distance

    def state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rv = x[:3] / LEVER
        angle = float(np.linalg.norm(rv))
        rot = np.eye(3) if angle < 1e-12 else rot_axis_angle(rv / angle, np.asarray(angle))
        c = self.centre
        twist = make_transform(rot, c + x[3:6] - rot @ c)
        palm = twist @ self.palm0
        q = joints_from(self.spec, actuated(self.spec, self.q0) + x[6:] / LEVER, self.q0)
        return palm, q

    def __call__(self, x: np.ndarray) -> tuple[float, float, bool]:
        """(objective m^2, mean contact error m, constraints met) at ``x``."""
        palm, q = self.state(x)
        w = self.world
        w.set_state(palm, q)
        near = w.distances(2 * self.tol)
        c_patch, _, flush, nearest = patch_contacts(w, self.spec, self.pad_rows, self.tol)
        touch = near.on_object[self.pad_rows]
        point = (flush < FLUSH_PROBES) & np.isfinite(touch).all(1)
        cp = np.where(point[:, None], touch, c_patch)
        # A pad with no face probe near the surface is worse than any pad on it: LOST m off.
        err = np.linalg.norm(cp - self.targets, axis=1)
        err = np.where(np.isfinite(err), err, LOST)
        dp = near.distance[self.pad_rows]
        # Beyond the link query's reach the nearest face probe measures the pad's gap.
        gap = np.where(np.isfinite(dp), dp, np.where(np.isfinite(nearest), nearest, LOST))
        f = float((err**2).sum())
        others = np.ones(len(near.distance), bool)
        others[self.pad_rows] = False
        clear = np.maximum(2 * self.tol - near.distance[others], 0.0)
        # touching (gap <= tol/2), not penetrating, non-pad links clear
        penalty = float((np.maximum(gap - 0.5 * self.tol, 0.0) ** 2).sum()
                        + (np.minimum(gap, 0.0) ** 2).sum() + (clear**2).sum())
        done = bool((gap <= self.tol).all() and (gap >= -1e-4).all() and (clear == 0).all())
        return f + PENALTY * penalty, float(err.mean()), done


def descend(world, spec: HandSpec, palm0: np.ndarray, q0: np.ndarray, targets: np.ndarray,
            cfg: RealizeConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the descent; returns (palm2obj (4,4), joints (8,), error per iteration (n+1,) m)."""
    obj = _Objective(world, spec, palm0, q0, targets, cfg)
    x = np.zeros(13)
    f, e, done = obj(x)
    trace = [e]
    step = cfg.descent_step
    h = 1e-4
    for _ in range(cfg.descent_iters):
        if e < cfg.descent_tolerance and done:
            break
        g = np.empty(13)
        for k in range(13):
            xk = x.copy()
            xk[k] += h
            g[k] = (obj(xk)[0] - f) / h
        improved = False
        for _ in range(10):
            xn = x - step * g
            fn, en, dn = obj(xn)
            if fn < f:
                x, f, e, done = xn, fn, en, dn
                step = min(step * 1.5, 4 * cfg.descent_step)
                improved = True
                break
            step *= 0.5
        trace.append(e)
        if not improved:
            break
        # Stalled: the error fell by less than STALL_GAIN over the last STALL_ITERS iterations.
        if done and len(trace) > STALL_ITERS and trace[-STALL_ITERS - 1] - e < STALL_GAIN:
            break
    palm, q = obj.state(x)
    return palm, q, np.asarray(trace)
