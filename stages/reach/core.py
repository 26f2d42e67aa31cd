"""The sampled reachability manifold of a hand (docs/CONVENTIONS.md §4, paper §IV-B), pure numpy.

Rejection sampling of the postures the real hand can take: the spread uniform in its range
(one motor for F1 and F2), every proximal uniform in its range and every distal uniform between
its coupled value (proximal x ratio: no breakaway) and its limit (after a TorqueSwitch
breakaway). A drawn posture is kept when, tested in this order:

1. ``pads_close``   no two pad centres are closer than ``min_pad_distance`` (one pad width);
2. ``not_facing``   every pad normal points into the triangle of pad centres: its cosine to the
   direction from its centre towards the mean of the other two centres exceeds ``facing_min_cos``;
3. ``collision``    no two non-adjacent links overlap (:func:`fgs.hand.shapes.self_collision`).

The first failed test is the posture's rejection reason. A kept posture is stored with its pad
centres, pad normals (palm frame) and its 6-number code (:func:`contact_code`).

``reach.contact_region`` chooses where a finger touches. ``pad_centre`` (default, docs/CONVENTIONS.md §4): the
centre of the distal link's inner face. ``pad`` / ``pad_and_tip`` (our extension) also draw,
per finger, a contact point along the face (and round the fingertip), so the tests and the code
use that point and its surface normal: the Barrett's pads are parallel to each other only when
they are >= ~13 cm apart, and small objects are pinched on the tilted pad or the tip round.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fgs.errors import NoResultError
from fgs.hand.coupling import joints_from_parts
from fgs.hand.kinematics import chain, pads_from_chain
from fgs.hand.model import HandModel
from fgs.hand.shapes import self_collision_margin_chain
from fgs.reach.code import code_of
from fgs.reach.config import ReachConfig

log = logging.getLogger(__name__)

#: Rejection reasons, index = code stored per drawn posture (0 = kept).
REASONS = ("accepted", "pads_close", "not_facing", "collision")


@dataclass(frozen=True)
class ReachSet:
    """K reachable postures of one hand, palm frame.

    joints      : (K, 8) float64, rad, ``JOINT_NAMES`` order
    pad_centres : (K, 3, 3) float64, m, F1, F2, F3
    pad_normals : (K, 3, 3) float64, unit, out of the pad faces
    codes       : (K, 6) float64, :func:`contact_code` of the pads
    drawn       : int, postures drawn to get the K kept ones
    rejected    : {reason: count} over ``REASONS[1:]``
    length_scale: float, m, L_h of the codes
    hand        : str, hand name
    contact_region: str, where the contacts lie (``reach.contact_region``); with
        ``pad_centre`` the contacts are the pad centres and normals; otherwise ``pad_centres``
        and ``pad_normals`` hold the sampled contact points and normals on the distal links
    local_points, local_normals : (K, 3, 3) float64 or None, the same contacts in each distal
        link's frame (m, unit), so a simulator knows which point of the finger should touch
    code        : ``paper`` (the 6 numbers, ``codes (K, 6)``) or ``complete`` (``(K, 12)``),
        :mod:`fgs.reach.code`
    fitted      : int, how many of the K (the last ones) are tip-pinch samples found by fitting
        the hand to generated slabs (:mod:`fgs.reach.pinch`), not drawn
    """

    joints: np.ndarray
    pad_centres: np.ndarray
    pad_normals: np.ndarray
    codes: np.ndarray
    drawn: int
    rejected: dict[str, int] = field(default_factory=dict)
    length_scale: float = 0.1
    hand: str = ""
    contact_region: str = "pad_centre"
    local_points: np.ndarray | None = None
    local_normals: np.ndarray | None = None
    code: str = "paper"
    fitted: int = 0

    @property
    def n_samples(self) -> int:
        return int(self.joints.shape[0])

    @property
    def acceptance_rate(self) -> float:
        """Kept share of the drawn postures (the fitted samples were not drawn)."""
        return (self.n_samples - self.fitted) / self.drawn if self.drawn else 0.0


def draw_postures(hand: HandModel, rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 8)`` joint vectors the drive can produce: spread, proximals uniform in their
    limits, each distal uniform in ``[ratio x proximal, limit]``."""
    fingers = hand.fingers
    s_joint = hand.spread_joints[0]
    spread = rng.uniform(hand.lower[s_joint], hand.upper[s_joint], n)
    p_lo = np.array([hand.lower[f.proximal] for f in fingers])
    p_hi = np.array([hand.upper[f.proximal] for f in fingers])
    d_hi = np.array([hand.upper[f.distal] for f in fingers])
    prox = rng.uniform(p_lo, p_hi, (n, 3))
    d_lo = np.minimum(hand.distal_ratio * prox, d_hi)
    dist = d_lo + rng.random((n, 3)) * (d_hi - d_lo)
    return joints_from_parts(hand, spread, prox, dist)


def pair_distances(centres: np.ndarray) -> np.ndarray:
    """(..., 3) distances of pad pairs (1,2), (1,3), (2,3) from ``centres (..., 3, 3)``."""
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    return np.linalg.norm(centres[..., i, :] - centres[..., j, :], axis=-1)


def facing_cosines(centres: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(..., 3) cosine between each pad normal and the direction from its centre to the mean
    of the other two centres (> 0: the normal points into the triangle of pad centres)."""
    others = (centres.sum(axis=-2, keepdims=True) - centres) / 2.0
    to = others - centres
    norm = np.maximum(np.linalg.norm(to, axis=-1), 1e-12)
    return np.einsum("...i,...i->...", normals, to) / norm


def draw_contacts(hand: HandModel, rng: np.random.Generator, n: int,
                  region: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Contact points and normals on the distal links, distal-link frame, ``(n, 3, 3)`` each.

    ``pad_centre``: ``None`` (the pad centre and face normal, docs/CONVENTIONS.md §4). ``pad``: a point
    uniform along the face's centre line (u in [0, pad length]), face normal. ``pad_and_tip``:
    the same face line continued round the tip (the arc of radius ``pad.offset`` about
    (u = length, v = 0), normal turning from the face normal to the finger's direction), a
    point uniform over the whole line's length.
    """
    if region == "pad_centre":
        return None
    pad = hand.pad
    face_len = pad.length
    arc_len = pad.offset * np.pi / 2 if region == "pad_and_tip" else 0.0
    s = rng.random((n, 3)) * (face_len + arc_len)
    beta = np.clip((s - face_len) / max(pad.offset, 1e-12), 0.0, np.pi / 2)
    on_face = s <= face_len
    u = np.where(on_face, s, face_len + pad.offset * np.sin(beta))
    v = np.where(on_face, pad.offset, pad.offset * np.cos(beta))
    nu = np.where(on_face, 0.0, np.sin(beta))
    nv = np.where(on_face, 1.0, np.cos(beta))
    r = pad.face2link[:3, :3]
    pts = np.stack([u, v, np.zeros_like(u)], -1) @ r.T
    nrm = np.stack([nu, nv, np.zeros_like(u)], -1) @ r.T
    return pts, nrm


def contacts_from_chain(hand: HandModel, rots: np.ndarray, trans: np.ndarray,
                        local: tuple[np.ndarray, np.ndarray] | None):
    """Palm-frame contacts ``(points (n,3,3), normals (n,3,3))`` of :func:`draw_contacts`."""
    if local is None:
        return pads_from_chain(hand, rots, trans)
    idx = list(hand.pad_links)
    r = rots[idx]  # (3, n, 3, 3)
    pts = np.einsum("fkij,kfj->kfi", r, local[0]) + trans[idx].transpose(1, 0, 2)
    nrm = np.einsum("fkij,kfj->kfi", r, local[1])
    return pts, nrm


def classify(hand: HandModel, joints: np.ndarray, cfg: ReachConfig,
             local: tuple[np.ndarray, np.ndarray] | None = None):
    """Test drawn postures ``joints (n, 8)`` with contacts ``local`` (:func:`draw_contacts`,
    ``None`` = pad centres).

    Returns ``(reason (n,) int8 into REASONS, contact points (n,3,3), normals (n,3,3))``.
    The expensive collision test runs only on postures that passed the cheap tests.
    """
    rots, trans = chain(hand, joints)
    c, nrm = contacts_from_chain(hand, rots, trans, local)
    reason = np.zeros(len(joints), dtype=np.int8)
    close = pair_distances(c).min(axis=1) < cfg.min_pad_distance
    reason[close] = REASONS.index("pads_close")
    facing = facing_cosines(c, nrm).min(axis=1) > cfg.facing_min_cos
    reason[(reason == 0) & ~facing] = REASONS.index("not_facing")
    todo = np.flatnonzero(reason == 0)
    if todo.size:
        hit = self_collision_margin_chain(hand, rots[:, todo], trans[:, todo]) < 0.0
        reason[todo[hit]] = REASONS.index("collision")
    return reason, c, nrm


def build_reach_set(
    hand: HandModel,
    cfg: ReachConfig,
    rng: np.random.Generator,
    progress: Callable[[int], None] | None = None,
) -> ReachSet:
    """Draw batches of ``cfg.batch`` postures until ``cfg.samples`` are kept, then add the
    tip-pinch samples of :func:`fgs.reach.pinch.add_pinch_samples` (``cfg.pinch_rounds``).

    ``progress(n_new)`` is called after each batch with the number of newly kept postures.
    Raises :class:`NoResultError` when ``cfg.max_draws`` postures give fewer than requested.
    """
    kept_j, kept_c, kept_n, kept_lp, kept_ln = [], [], [], [], []
    counts = np.zeros(len(REASONS), dtype=np.int64)
    n_kept = drawn = 0
    while n_kept < cfg.samples:
        if drawn >= cfg.max_draws:
            raise NoResultError(
                f"hand {hand.name}: only {n_kept} of {cfg.samples} postures accepted in "
                f"{drawn} draws (reach.max_draws); rejections: "
                + ", ".join(f"{r} {int(n)}" for r, n in zip(REASONS[1:], counts[1:], strict=True))
            )
        n = min(cfg.batch, cfg.max_draws - drawn)
        q = draw_postures(hand, rng, n)
        local = draw_contacts(hand, rng, n, cfg.contact_region)
        reason, c, nrm = classify(hand, q, cfg, local)
        ok = np.flatnonzero(reason == 0)
        take = ok[: cfg.samples - n_kept]
        # Count only up to the last posture used, so the statistics describe the kept set.
        used = n if take.size == ok.size else int(take[-1]) + 1
        counts += np.bincount(reason[:used], minlength=len(REASONS))
        drawn += used
        kept_j.append(q[take])
        kept_c.append(c[take])
        kept_n.append(nrm[take])
        if local is not None:
            kept_lp.append(local[0][take])
            kept_ln.append(local[1][take])
        n_kept += take.size
        log.debug("reach batch: %d drawn, %d kept (total %d)", used, take.size, n_kept)
        if progress is not None:
            progress(int(take.size))
    centres = np.concatenate(kept_c)
    normals = np.concatenate(kept_n)
    drawn_set = ReachSet(
        joints=np.concatenate(kept_j),
        pad_centres=centres,
        pad_normals=normals,
        codes=code_of(cfg.code, centres, normals, cfg.length_scale),
        drawn=int(drawn),
        rejected={r: int(n) for r, n in zip(REASONS[1:], counts[1:], strict=True)},
        length_scale=cfg.length_scale,
        hand=hand.name,
        contact_region=cfg.contact_region,
        local_points=np.concatenate(kept_lp) if kept_lp else None,
        local_normals=np.concatenate(kept_ln) if kept_ln else None,
        code=cfg.code,
    )
    from fgs.reach.pinch import add_pinch_samples  # it builds on this module

    return add_pinch_samples(hand, drawn_set, cfg, rng)
