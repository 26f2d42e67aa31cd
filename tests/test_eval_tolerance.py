"""Positioning-error tolerance and observed share on a sphere with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.eval.tolerance import (
    observed_share,
    perturbed_contacts,
    perturbed_quality,
    perturbed_quality_reference,
)


def fibonacci_sphere(n: int, radius: float) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return radius * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                              np.cos(phi)], 1)


@pytest.fixture(scope="module")
def sphere():
    pts = fibonacci_sphere(4000, 0.05)
    return pts, pts / 0.05


def equator_grasp(radius: float) -> tuple[np.ndarray, np.ndarray]:
    a = 2 * np.pi * np.arange(3) / 3
    n = np.stack([np.cos(a), np.sin(a), np.zeros(3)], 1)
    return (radius * n)[None], n[None]


def test_perturbed_contacts_stay_within_radius_and_on_the_same_side(sphere):
    pts, nrm = sphere
    c, n = equator_grasp(0.05)
    idx = perturbed_contacts(c, n, pts, nrm, 0.01, 50, np.random.default_rng(0))
    assert idx.shape == (1, 50, 3)
    moved = pts[idx[0]]  # (50, 3, 3)
    assert (np.linalg.norm(moved - c[0][None], axis=2) <= 0.01 + 1e-12).all()
    assert (np.einsum("sjk,jk->sj", nrm[idx[0]], n[0]) > 0).all()
    assert len(np.unique(idx[0, :, 0])) > 10  # really perturbed


def test_a_thin_plate_does_not_jump_to_the_other_side():
    rng = np.random.default_rng(1)
    top = np.c_[rng.uniform(-0.05, 0.05, (500, 2)), np.full(500, 0.001)]
    bottom = top * [1, 1, -1]
    pts = np.vstack([top, bottom])
    nrm = np.vstack([np.tile([0, 0, 1.0], (500, 1)), np.tile([0, 0, -1.0], (500, 1))])
    c = np.array([[[0, 0, 0.001]] * 3])
    n = np.array([[[0, 0, 1.0]] * 3])
    idx = perturbed_contacts(c, n, pts, nrm, 0.02, 30, rng)
    assert (idx < 500).all()


def test_equator_grasp_is_tolerant_and_matches_the_reference(sphere):
    pts, nrm = sphere
    c, n = equator_grasp(0.05)
    q = perturbed_quality(c, n, pts, nrm, np.zeros(3), 0.05, 0.0115, 40,
                          np.random.default_rng(2))
    assert q.shape == (1, 40)
    assert (q > 0).mean() > 0.95  # small moves on a sphere keep force closure
    idx = perturbed_contacts(c, n, pts, nrm, 0.0115, 40, np.random.default_rng(2))
    ref = perturbed_quality_reference(idx, pts, nrm, np.zeros(3), 0.05)
    np.testing.assert_allclose(q, ref, atol=1e-9)


def test_larger_errors_lose_more_stability(sphere):
    pts, nrm = sphere
    # Three contacts bunched on one side: barely force closure, so moves break it.
    a = np.radians([0.0, 100.0, 200.0])
    n = np.stack([np.cos(a), np.sin(a), np.zeros(3)], 1)[None]
    small = perturbed_quality(0.05 * n, n, pts, nrm, np.zeros(3), 0.05, 0.005, 200,
                              np.random.default_rng(3))
    large = perturbed_quality(0.05 * n, n, pts, nrm, np.zeros(3), 0.05, 0.04, 200,
                              np.random.default_rng(3))
    assert (small > 0).mean() >= (large > 0).mean()


def test_observed_share_counts_contacts_near_observed_points():
    observed = np.array([[0, 0, 0], [1, 0, 0]], float)
    contacts = np.array([[[0, 0, 0.001], [1, 0.002, 0], [5, 5, 5]],
                         [[np.nan] * 3, [0, 0, 0], [1, 0, 0]]])
    np.testing.assert_allclose(observed_share(contacts, observed, 0.003), [2 / 3, 2 / 3])
