"""Grasp quality ε (docs/CONVENTIONS.md §5): reference values, invariants, batch = scalar reference."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgs.errors import InputError
from fgs.geometry.transforms import random_rotation
from fgs.quality.core import (
    GraspQuality,
    cone_wrenches,
    epsilon,
    epsilon_reference,
    narrowed_friction,
    tangent_basis,
)

PHI = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
EQUATOR = np.stack([np.cos(PHI), np.sin(PHI), np.zeros(3)], axis=1)


def _equator_wrenches(**kw):
    return cone_wrenches(EQUATOR, -EQUATOR, np.zeros(3), 1.0, 0.5, 8, **kw)


def _random_sphere_grasps(rng, n, noise=0.3, contacts=3, mu=0.5, k=8):
    out = []
    for _ in range(n):
        p = rng.normal(size=(contacts, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        nin = -p + noise * rng.normal(size=p.shape)
        nin /= np.linalg.norm(nin, axis=1, keepdims=True)
        out.append(cone_wrenches(p, nin, np.zeros(3), 1.0, mu, k))
    return np.array(out)


@pytest.mark.parametrize(
    ("kw", "expected"),
    [({}, 0.275925), ({"phase": np.pi / 8}, 0.266737), ({"unit_edges": True}, 0.246795)],
)
def test_reference_values_sphere_equator(kw, expected):
    w = _equator_wrenches(**kw)
    assert epsilon_reference(w) == pytest.approx(expected, abs=1e-6)
    assert epsilon(w[None])[0] == pytest.approx(expected, abs=1e-6)


def test_two_antipodal_contacts_on_a_cube_give_zero():
    p = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    w = cone_wrenches(p, -np.sign(p), np.zeros(3), 0.5 * np.sqrt(3), 0.5, 8)
    assert epsilon_reference(w) == 0.0
    assert epsilon(w[None])[0] == 0.0


@pytest.mark.parametrize("signed", [False, True])
def test_an_origin_on_the_hull_boundary_is_not_force_closure(signed):
    # Two antipodal contacts on the x faces of a box and a third on its +y face, in the
    # plane x = 0: the wrench hull has the origin on a facet, and ε computes as ~1e-16
    # (round-off, either sign). Such grasps passed the final check and never held.
    p = np.array([[0.035, 0.0, 0.02], [-0.035, 0.0, 0.02], [0.0, 0.035, -0.03]])
    n_out = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    w = cone_wrenches(p, -n_out, np.zeros(3), 0.1, 0.5, 8)
    assert epsilon_reference(w, signed=signed) == 0.0
    assert epsilon(w[None], signed=signed)[0] == 0.0
    # with the third contact level with the pair it is force closure by a margin
    p[2, 2] = 0.02
    w = cone_wrenches(p, -n_out, np.zeros(3), 0.1, 0.5, 8)
    assert epsilon(w[None])[0] > 1e-6


def test_tangent_convention():
    n = np.array([[0.0, 0.0, 1.0], [0.95, 0.0, np.sqrt(1 - 0.95**2)]])
    t1, t2 = tangent_basis(n)
    np.testing.assert_allclose(t1[0], np.cross(n[0], [1, 0, 0]))
    expected = np.cross(n[1], [0, 1, 0])
    np.testing.assert_allclose(t1[1], expected / np.linalg.norm(expected))
    np.testing.assert_allclose(t2, np.cross(n, t1))


def test_batch_equals_reference_on_random_grasps():
    rng = np.random.default_rng(3)
    w = _random_sphere_grasps(rng, 150)
    ref = np.array([epsilon_reference(g) for g in w])
    assert 0.1 < (ref > 0).mean() < 0.9  # both force-closure and non-closure cases are covered
    np.testing.assert_allclose(epsilon(w, chunk=64), ref, atol=1e-10)


def test_signed_epsilon_is_negative_outside_and_matches_qhull():
    rng = np.random.default_rng(8)
    w = _random_sphere_grasps(rng, 80)
    ref = np.array([epsilon_reference(g, signed=True) for g in w])
    assert (ref < 0).any() and (ref > 0).any()
    fast = epsilon(w, signed=True)
    np.testing.assert_allclose(fast, ref, atol=1e-10)
    np.testing.assert_allclose(np.maximum(fast, 0), epsilon(w), atol=1e-12)


def test_batch_equals_reference_on_a_box_and_other_cone_sizes():
    box = trimesh.creation.box(extents=(0.08, 0.05, 0.2))
    rng = np.random.default_rng(4)
    pts, faces = trimesh.sample.sample_surface(box, 300, seed=5)
    normals = box.face_normals[faces]
    c = pts.mean(0)
    lam = np.linalg.norm(pts - c, axis=1).max()
    for mu, k in ((0.5, 8), (0.3, 6), (0.8, 12)):
        triples = rng.integers(0, len(pts), size=(60, 3))
        w = cone_wrenches(pts, -normals, c, lam, mu, k)[triples]
        ref = np.array([epsilon_reference(g) for g in w])
        np.testing.assert_allclose(epsilon(w), ref, atol=1e-10)


def test_rigid_motion_invariance():
    rng = np.random.default_rng(5)
    w = _random_sphere_grasps(rng, 40)
    base = epsilon(w)
    # An orthogonal map of wrench space (a rotation applied to forces and torques) keeps ε.
    r = random_rotation(rng)
    big = np.zeros((6, 6))
    big[:3, :3] = big[3:, 3:] = r
    np.testing.assert_allclose(epsilon(w @ big.T), base, atol=1e-10)
    # Moving object and contacts rigidly: translation changes nothing; rotation changes only the
    # cone's rotation about its normal (t1 is tied to the frame's x axis), which vanishes as k grows.
    p = np.array([[1.0, 0, 0], [-0.5, 0.8, 0.1], [-0.4, -0.7, 0.3]])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    t = np.array([0.3, -2.0, 5.0])
    e0 = epsilon_reference(cone_wrenches(p, -p, np.zeros(3), 1.0, 0.5, 8))
    e1 = epsilon_reference(cone_wrenches(p + t, -p, t, 1.0, 0.5, 8))
    assert e1 == pytest.approx(e0, abs=1e-12)
    e_fine = epsilon_reference(cone_wrenches(p, -p, np.zeros(3), 1.0, 0.5, 48))
    e_rot = epsilon_reference(cone_wrenches(p @ r.T + t, -p @ r.T, t, 1.0, 0.5, 48))
    assert e_rot == pytest.approx(e_fine, rel=0.01)


def test_non_decreasing_in_mu_and_with_an_added_contact():
    rng = np.random.default_rng(6)
    for _ in range(15):
        p = rng.normal(size=(4, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        values = [epsilon_reference(cone_wrenches(p[:3], -p[:3], np.zeros(3), 1.0, mu, 8))
                  for mu in (0.2, 0.4, 0.6, 0.9)]
        assert all(b >= a - 1e-12 for a, b in zip(values, values[1:], strict=False))
        w3 = cone_wrenches(p[:3], -p[:3], np.zeros(3), 1.0, 0.5, 8)
        w4 = cone_wrenches(p, -p, np.zeros(3), 1.0, 0.5, 8)
        assert epsilon(w4[None])[0] >= epsilon(w3[None])[0] - 1e-12


def test_degenerate_inputs_give_zero_not_an_error():
    same = np.tile(EQUATOR[:1], (3, 1))
    w = cone_wrenches(same, -same, np.zeros(3), 1.0, 0.5, 8)
    assert epsilon(w[None])[0] == 0.0
    assert epsilon_reference(np.zeros((24, 6))) == 0.0
    # All contacts on one side: the origin is outside the hull.
    p = np.array([[1.0, 0, 0], [0.9, 0.3, 0.0], [0.9, -0.3, 0.1]])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    assert epsilon(cone_wrenches(p, -p, np.zeros(3), 1.0, 0.5, 8)[None])[0] == 0.0


def test_grasp_quality_indexes_precomputed_wrenches():
    rng = np.random.default_rng(7)
    p = rng.normal(size=(30, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    q = GraspQuality(p, p, np.zeros(3), 1.0)
    triples = rng.integers(0, 30, size=(20, 3))
    expected = [epsilon_reference(cone_wrenches(p[t], -p[t], np.zeros(3), 1.0, 0.5, 8))
                for t in triples]
    np.testing.assert_allclose(q(triples), expected, atol=1e-10)
    assert q.evaluations == 20


def test_bad_shapes_raise_input_error():
    with pytest.raises(InputError):
        cone_wrenches(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3), 1.0, 0.5, 8)
    with pytest.raises(InputError):
        cone_wrenches(np.full((3, 3), np.nan), np.ones((3, 3)), np.zeros(3), 1.0, 0.5, 8)
    with pytest.raises(InputError):
        epsilon(np.zeros((4, 5)))


def test_first_closure_takes_a_margin():
    """first_closure(q_min=...): only a triple with ε ≥ q_min counts; 0 is plain force closure."""
    from fgs.quality.core import first_closure

    eps = np.array([0.0, 0.002, 0.0005])

    def quality(part):
        return eps[part[:, 0]]

    triples = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
    assert first_closure(quality, triples)[0]
    assert first_closure(quality, triples, q_min=0.002)[0]
    assert not first_closure(quality, triples, q_min=0.0021)[0]
    assert not first_closure(quality, triples[[0]], q_min=0.0)[0]


def test_narrowed_friction_keeps_closure_whatever_the_normals_within_the_margin():
    """narrowed_friction: a grasp in force closure with the narrowed cones stays so with the
    full cones about any normals within the margin (k = 48, so that the cone's polygon is its
    circle to 0.06 degrees); and the margin is not vacuous, some grasps closing with the full
    cones fail with the narrowed ones."""
    mu, k, margin = 0.5, 48, np.radians(10.0)
    mu_n = narrowed_friction(mu, margin)
    assert mu_n == pytest.approx(np.tan(np.arctan(mu) - margin))
    assert narrowed_friction(mu, 0.0) == pytest.approx(mu)
    assert narrowed_friction(mu, np.arctan(mu)) == 0.0 == narrowed_friction(mu, 1.0)
    rng = np.random.default_rng(11)
    closed = lost = 0
    for _ in range(60):
        p = rng.normal(size=(3, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        nin = -p + 0.1 * rng.normal(size=p.shape)
        nin /= np.linalg.norm(nin, axis=1, keepdims=True)
        narrow = epsilon(cone_wrenches(p, nin, np.zeros(3), 1.0, mu_n, k)[None])[0]
        full = epsilon(cone_wrenches(p, nin, np.zeros(3), 1.0, mu, k)[None])[0]
        lost += int(full > 0 and not narrow > 0)
        if not narrow > 0:
            continue
        closed += 1
        for _ in range(4):
            axis = np.cross(nin, rng.normal(size=(3, 3)))
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            turn = rng.uniform(0.0, margin - np.radians(0.1), (3, 1))
            tilted = nin * np.cos(turn) + np.cross(axis, nin) * np.sin(turn)
            assert epsilon(cone_wrenches(p, tilted, np.zeros(3), 1.0, mu, k)[None])[0] > 0
    assert closed >= 10 and lost >= 1
