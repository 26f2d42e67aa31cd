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
