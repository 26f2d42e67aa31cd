"""Rigid transforms, quaternions and the rigid fit."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.geometry import transforms as tf


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def test_quaternion_round_trip(rng):
    r = tf.random_rotation(rng, 50)
    q = tf.matrix_to_quat(r)
    assert np.allclose(np.linalg.norm(q, axis=1), 1)
    assert (q[:, 0] >= 0).all()
    assert np.allclose(tf.quat_to_matrix(q), r, atol=1e-12)


def test_quaternion_order_conversion():
    q = np.array([0.5, 0.1, 0.2, 0.3])
    assert np.allclose(tf.quat_wxyz_to_xyzw(q), [0.1, 0.2, 0.3, 0.5])
    assert np.allclose(tf.quat_xyzw_to_wxyz(tf.quat_wxyz_to_xyzw(q)), q)


def test_axis_angle_matches_rpy():
    r = tf.rot_axis_angle(np.array([0, 0, 1.0]), np.array(np.pi / 2))
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(tf.rpy_matrix(0, 0, np.pi / 2), r)
    # URDF rpy: roll about x first, then pitch about y, then yaw about z (fixed axes)
    a = tf.rpy_matrix(0.3, -0.2, 1.1)
    b = tf.rot_axis_angle([0, 0, 1.0], 1.1) @ tf.rot_axis_angle([0, 1.0, 0], -0.2) @ \
        tf.rot_axis_angle([1.0, 0, 0], 0.3)
    assert np.allclose(a, b)


def test_invert_apply(rng):
    t = tf.make_transform(tf.random_rotation(rng), rng.normal(size=3))
    p = rng.normal(size=(7, 3))
    assert np.allclose(tf.apply(tf.invert(t), tf.apply(t, p)), p)
    assert np.allclose(tf.invert(t) @ t, np.eye(4))


def test_fit_rigid_recovers_a_motion(rng):
    t = tf.make_transform(tf.random_rotation(rng), rng.normal(size=3))
    src = rng.normal(size=(3, 3))
    n = rng.normal(size=(3, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    fit = tf.fit_rigid(src, tf.apply(t, src), n, tf.rotate(t, n))
    assert np.allclose(fit, t, atol=1e-9)
    assert np.isclose(np.linalg.det(fit[:3, :3]), 1)


def test_fit_rigid_batched_equals_single(rng):
    src = rng.normal(size=(4, 3, 3))
    dst = rng.normal(size=(4, 3, 3))
    batch = tf.fit_rigid(src, dst)
    for i in range(4):
        assert np.allclose(batch[i], tf.fit_rigid(src[i], dst[i]))


def _objective(r, h):
    """Σ bᵢ · R aᵢ = tr(R h) for h = Σ aᵢ bᵢᵀ."""
    return np.einsum("...ij,...ji->...", r, h)


def test_best_rotation_quaternions_is_the_rigid_fits_rotation(rng):
    # unmatched random sets, so that the unconstrained optimum is a reflection in about half of
    # them (the case fit_rigid's determinant fix exists for), and noisy copies of a motion
    src, dst = rng.normal(size=(2, 2000, 6, 3))
    r_true = tf.random_rotation(rng, 1000)
    dst[1000:] = src[1000:] @ r_true.swapaxes(-1, -2) + 0.01 * rng.normal(size=(1000, 6, 3))
    h, _, _ = tf.rigid_correlation(src[..., :3, :], dst[..., :3, :], src[..., 3:, :],
                                   dst[..., 3:, :], normal_weight=0.05)
    assert (np.linalg.det(h[:1000]) < 0).mean() > 0.3
    svd = tf.fit_rigid(src[..., :3, :], dst[..., :3, :], src[..., 3:, :], dst[..., 3:, :])
    q = tf.best_rotation_quaternions(h)
    assert q.shape == (2000, 4)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0)
    r = tf.quat_to_matrix(q)
    assert np.allclose(np.linalg.det(r), 1.0)
    assert np.all(_objective(r, h) >= _objective(svd[..., :3, :3], h) - 1e-12)
    assert np.allclose(r, svd[..., :3, :3], atol=1e-9)


def test_best_rotation_quaternions_recovers_a_rotation_and_keeps_shapes(rng):
    r_true = tf.random_rotation(rng, 12).reshape(3, 4, 3, 3)
    a = rng.normal(size=(3, 4, 5, 3))
    h = a.swapaxes(-1, -2) @ (a @ r_true.swapaxes(-1, -2))
    q = tf.best_rotation_quaternions(h)
    assert q.shape == (3, 4, 4)
    assert np.allclose(tf.quat_to_matrix(q), r_true, atol=1e-10)
    one = tf.best_rotation_quaternions(h[0, 0])
    assert one.shape == (4,) and np.allclose(tf.quat_to_matrix(one), r_true[0, 0], atol=1e-10)
    # the identity, where N's largest eigenvalue is simple and the others coincide
    assert np.allclose(tf.quat_to_matrix(tf.best_rotation_quaternions(np.eye(3))), np.eye(3))


def test_best_rotation_quaternions_falls_back_where_the_rotation_is_not_unique(rng):
    # collinear points, no normals: the rotation about their line is free (N's largest
    # eigenvalue is double and the adjugate vanishes); nearly collinear ones, where the
    # adjugate's direction is ill-conditioned; and no data at all. Each gets fit_rigid's answer.
    line = np.outer(np.linspace(-1.0, 1.0, 6), [1.0, 2.0, 0.5])
    src = np.stack([line, line + 1e-4 * rng.normal(size=line.shape),
                    line + 1e-3 * rng.normal(size=line.shape)])
    r_true = tf.random_rotation(rng, 3)
    dst = src @ r_true.swapaxes(-1, -2)
    h, _, _ = tf.rigid_correlation(src, dst)
    h = np.concatenate([h, np.zeros((1, 3, 3))])
    q = tf.best_rotation_quaternions(h)
    assert np.isfinite(q).all() and np.allclose(np.linalg.norm(q, axis=-1), 1.0)
    r = tf.quat_to_matrix(q)
    svd = tf.fit_rigid(src, dst)[..., :3, :3]
    np.testing.assert_allclose(r[:3], svd, atol=1e-8)
    np.testing.assert_allclose(r[1:3], r_true[1:], atol=1e-6)  # the noisy lines pin it
    np.testing.assert_allclose(r[3], np.eye(3), atol=1e-12)  # the SVD's answer for h = 0
