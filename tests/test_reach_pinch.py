"""Tip-pinch samples fitted to generated slabs (fgs.reach.pinch)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgs.hand import load_hand
from fgs.reach.code import code_of
from fgs.reach.config import ReachConfig
from fgs.reach.core import REASONS, build_reach_set, classify
from fgs.reach.pinch import (
    PINCH_SPAN,
    PINCH_THICKNESS,
    PINCH_TILT_DEG,
    add_pinch_samples,
    slab_targets,
)
from fgs.reach.query import ReachIndex

HAND = load_hand("barrett_bh8_282")
BASE = ReachConfig(samples=4000, batch=4000, pinch_rounds=0)


@pytest.fixture(scope="module")
def sets():
    base = build_reach_set(HAND, BASE, np.random.default_rng(3))
    cfg = dataclasses.replace(BASE, pinch_rounds=2, pinch_targets=400)
    return base, cfg, add_pinch_samples(HAND, base, cfg, np.random.default_rng(4))


def test_slab_targets_lie_on_two_faces():
    c, m = slab_targets(np.random.default_rng(0), 2000)
    assert len(c) > 700 and c.shape[1:] == (3, 3) and m.shape == c.shape
    thick = c[:, 0, 2] - c[:, 2, 2]
    assert np.allclose(c[:, 0, 2], c[:, 1, 2])
    assert thick.min() >= PINCH_THICKNESS[0] and thick.max() <= PINCH_THICKNESS[1]
    span = np.linalg.norm(c[:, 0] - c[:, 1], axis=1)
    assert span.min() >= max(0.023, PINCH_SPAN[0]) - 1e-12 and span.max() <= PINCH_SPAN[1]
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    assert np.linalg.norm(c[:, i] - c[:, j], axis=-1).min() >= 0.023
    assert np.allclose(np.linalg.norm(m, axis=-1), 1.0)
    # F1, F2 face +z and F3 -z, tilted by the stated RMS angle
    assert (m[:, :2, 2] > 0).all() and (m[:, 2, 2] < 0).all()
    tilt = np.degrees(np.arccos(np.abs(m[..., 2])))
    assert np.sqrt(np.mean(tilt ** 2)) == pytest.approx(PINCH_TILT_DEG, rel=0.1)


def test_fitted_samples_are_ordinary_samples(sets):
    base, _, grown = sets
    k = base.n_samples
    assert grown.fitted == grown.n_samples - k > 0 and base.fitted == 0
    assert np.array_equal(grown.joints[:k], base.joints)
    j, lp, ln = grown.joints[k:], grown.local_points[k:], grown.local_normals[k:]
    reason, pc, pn = classify(HAND, j, BASE, (lp, ln))
    assert (reason == REASONS.index("accepted")).all()
    assert np.allclose(pc, grown.pad_centres[k:]) and np.allclose(pn, grown.pad_normals[k:])
    assert np.allclose(grown.codes[k:], code_of(grown.code, pc, pn, grown.length_scale))
    lo, hi = HAND.lower, HAND.upper
    assert (j >= lo - 1e-9).all() and (j <= hi + 1e-9).all()
    # they pinch: F3's contact normal opposes F1's and F2's
    assert (np.einsum("ki,ki->k", pn[:, 0], pn[:, 2]) < -0.5).mean() > 0.9
    assert grown.acceptance_rate == pytest.approx(base.acceptance_rate)


def test_thin_slab_pinches_get_nearer_samples(sets):
    base, _, grown = sets
    c, m = slab_targets(np.random.default_rng(99), 600)
    r0, _ = ReachIndex(base).query(c, m)
    r1, _ = ReachIndex(grown).query(c, m)
    assert (r1 <= r0 + 1e-12).all()  # a superset is never farther
    assert np.median(r1) < 0.8 * np.median(r0)


def test_deterministic_and_off_switches(sets):
    base, cfg, grown = sets
    again = add_pinch_samples(HAND, base, cfg, np.random.default_rng(4))
    assert np.array_equal(again.joints, grown.joints)
    assert add_pinch_samples(HAND, base, dataclasses.replace(cfg, pinch_rounds=0),
                             np.random.default_rng(4)) is base
    centre = build_reach_set(HAND, dataclasses.replace(BASE, samples=300, batch=300,
                                                       contact_region="pad_centre"),
                             np.random.default_rng(1))
    assert add_pinch_samples(HAND, centre, cfg, np.random.default_rng(4)) is centre
