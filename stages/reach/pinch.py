"""Tip-pinch samples for thin objects, found by fitting the hand to generated slabs (pure numpy).

Rejection sampling (:mod:`fgs.reach.core`) draws the joints uniformly, and the postures that
pinch something a few millimetres thick between the fingertips are a thin sliver of that joint
space: fingers closed far enough that F3's tip meets F1's and F2's, with the distal links'
tip rounds facing each other. A spoon's handle or a screwdriver's shaft needs exactly those, and
the uniform set holds so few that the search's nearest sample for such a contact set is far off
(its R stays above 0.3), so the search never proposes them.

:func:`add_pinch_samples` fills that sliver. Per round it generates ``cfg.pinch_targets``
contact sets on slabs ``PINCH_THICKNESS`` thick (F1 and F2 on one face, ``PINCH_SPAN`` apart,
F3 on the other face between them, every normal tilted by ``PINCH_TILT_DEG`` RMS), fits the hand
to each (:func:`fgs.hand.fit.fit_hand`, seeded from the nearest samples of the set so far), and
keeps the fits that touch within ``PINCH_POSITION_MAX`` and ``PINCH_NORMAL_MAX_DEG``. A kept
fit is an ordinary sample: its joints and its contact points on the distal links, put through
the same tests as a drawn posture (:func:`fgs.reach.core.classify`). Each round seeds from the
samples the previous rounds added, so the set grows into the sliver step by step. The shapes are
generated, never an object of the catalogue.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from fgs.geometry.transforms import fit_rigid
from fgs.hand.fit import fit_hand, surface_of
from fgs.hand.model import HandModel
from fgs.reach.code import code_of
from fgs.reach.config import ReachConfig
from fgs.reach.core import ReachSet, classify

log = logging.getLogger(__name__)

#: m, the slabs' thickness range: thinner than the uniform set reaches, up to a thick handle
PINCH_THICKNESS = (0.001, 0.012)
#: m, F1–F2 distance along the slab (from one pad width to most of the hand's span)
PINCH_SPAN = (0.023, 0.09)
#: m, F3's offset across the slab from the F1–F2 line
PINCH_ACROSS = 0.02
#: deg, RMS tilt of each contact normal off the slab's normal (curved handles, ridges)
PINCH_TILT_DEG = 15.0
#: a fit kept as a sample touches its targets this well (m, deg): a tenth of the final check's
PINCH_POSITION_MAX = 0.0005
PINCH_NORMAL_MAX_DEG = 5.0
#: seeds per target and LM iterations of the fit
PINCH_SEEDS = 8
PINCH_ITERATIONS = 60


def slab_targets(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n`` pinch contact sets on generated slabs: ``(contacts, normals_out)`` (k, 3, 3),
    m and unit, slab frame (mid-plane z = 0), fingers F1, F2 on +z and F3 on −z; sets whose
    contacts lie closer than one pad width (23 mm) are dropped."""
    t = rng.uniform(*PINCH_THICKNESS, n)
    d = rng.uniform(*PINCH_SPAN, n)
    lam = rng.uniform(0.2, 0.8, n)
    across = rng.uniform(-PINCH_ACROSS, PINCH_ACROSS, n)
    c = np.zeros((n, 3, 3))
    c[:, 0] = np.stack([-d / 2, np.zeros(n), t / 2], 1)
    c[:, 1] = np.stack([d / 2, np.zeros(n), t / 2], 1)
    c[:, 2] = np.stack([(lam - 0.5) * d, across, -t / 2], 1)
    side = np.array([1.0, 1.0, -1.0])
    base = np.zeros((n, 3, 3))
    base[..., 2] = side
    tilt = rng.normal(size=(n, 3, 3)) * np.radians(PINCH_TILT_DEG) / np.sqrt(2.0)
    tilt -= np.einsum("kfi,kfi->kf", tilt, base)[..., None] * base  # tangential only
    m = base + tilt
    m /= np.linalg.norm(m, axis=-1, keepdims=True)
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    ok = np.linalg.norm(c[:, i] - c[:, j], axis=-1).min(1) >= 0.023
    return c[ok], m[ok]


def _fit_round(hand: HandModel, rs: ReachSet, cfg: ReachConfig, rng: np.random.Generator):
    """The samples one round adds: ``(joints, local_points, local_normals, pad_centres,
    pad_normals)`` of the kept fits that pass :func:`classify`."""
    from fgs.reach.query import ReachIndex

    c, m = slab_targets(rng, cfg.pinch_targets)
    near = ReachIndex(rs).nearest(c, m, PINCH_SEEDS)
    palm = fit_rigid(rs.pad_centres[near], c[:, None], rs.pad_normals[near], -m[:, None])
    surf = surface_of(hand, rs.local_points[near])
    # The solver's options are pinned: the reach set must not change with fit_hand's defaults
    # (with the active set the spoon's pinch samples differ and it realizes 94 % against 98),
    # nor with its engine (the compiled one's last bits differ, and a few samples with them).
    f = fit_hand(hand, c, m, palm, rs.joints[near], surf, iterations=PINCH_ITERATIONS, keep=3,
                 hold="none", min_gain=1e-6, damping="marquardt", engine="numpy")
    good = (f.position_error.max(1) < PINCH_POSITION_MAX) \
        & (f.normal_error.max(1) < np.radians(PINCH_NORMAL_MAX_DEG))
    j, lp, ln = f.joints[good], f.local_points[good], f.local_normals[good]
    reason, pc, pn = classify(hand, j, cfg, (lp, ln))
    k = reason == 0
    log.debug("pinch round: %d targets, %d fitted, %d kept", len(c), int(good.sum()), int(k.sum()))
    return j[k], lp[k], ln[k], pc[k], pn[k]


def add_pinch_samples(hand: HandModel, rs: ReachSet, cfg: ReachConfig,
                      rng: np.random.Generator) -> ReachSet:
    """``rs`` with the tip-pinch samples of ``cfg.pinch_rounds`` rounds appended (module
    docstring); ``rs.fitted`` counts them. Needs contacts off the pad centre
    (``contact_region`` ``pad`` or ``pad_and_tip``): a pad-centre set is returned unchanged."""
    if cfg.pinch_rounds == 0 or cfg.pinch_targets == 0:
        return rs
    if rs.local_points is None or rs.local_normals is None:
        log.info("reach: no tip-pinch samples with contact_region %s (they touch off the pad "
                 "centre)", rs.contact_region)
        return rs
    added = 0
    for _ in range(cfg.pinch_rounds):
        j, lp, ln, pc, pn = _fit_round(hand, rs, cfg, rng)
        added += len(j)
        rs = dataclasses.replace(
            rs, joints=np.concatenate([rs.joints, j]),
            pad_centres=np.concatenate([rs.pad_centres, pc]),
            pad_normals=np.concatenate([rs.pad_normals, pn]),
            codes=np.concatenate([rs.codes, code_of(rs.code, pc, pn, rs.length_scale)]),
            local_points=np.concatenate([rs.local_points, lp]),
            local_normals=np.concatenate([rs.local_normals, ln]),
            fitted=rs.fitted + len(j))
    log.info("reach: %d tip-pinch samples added by fitting to generated slabs", added)
    return rs


__all__ = ["add_pinch_samples", "slab_targets"]
