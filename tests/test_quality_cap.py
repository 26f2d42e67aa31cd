"""The closure pre-filters (fgs.quality.core.may_close, plane_may_close): the smallest cap of
three normals and the normals' tilt out of the contacts' plane against their definitions, and
never ruling out a triple with ε > 0."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgs.geometry.transforms import random_rotation
from fgs.quality.core import (
    GraspQuality,
    cap_radius,
    cap_radius_reference,
    cone_wrenches,
    epsilon,
    may_close,
    plane_may_close,
)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("theta_deg", [5.0, 30.0, 60.0, 85.0])
def test_three_normals_around_an_axis_have_that_angle_as_radius(theta_deg):
    t = np.radians(theta_deg)
    phi = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    v = np.stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.full(3, np.cos(t))], 1)
    rot = random_rotation(np.random.default_rng(int(theta_deg)))
    v = v @ rot.T
    assert cap_radius(v[None, 0], v[None, 1], v[None, 2])[0] == pytest.approx(t, abs=1e-9)


def test_a_pair_decides_when_the_third_lies_between():
    a, b = _unit([1, 0, 0]), _unit([0, 1, 0])
    c = _unit([1, 1, 0.05])
    assert cap_radius(a[None], b[None], c[None])[0] == pytest.approx(np.pi / 4, abs=1e-12)


def test_cap_radius_equals_its_definition_on_random_triples():
    rng = np.random.default_rng(5)
    axis = _unit(rng.normal(size=3))
    # narrow and wide spreads about one direction: caps decided by a pair and by all three,
    # up to nearly a hemisphere (three vectors always fit in a closed one)
    v = _unit(axis + rng.normal(scale=1.0, size=(40, 3, 3)) * rng.uniform(0.1, 3, (40, 1, 1)))
    fast = cap_radius(v[:, 0], v[:, 1], v[:, 2])
    ref = np.array([cap_radius_reference(*t) for t in v])
    assert ref.min() < 0.5 and ref.max() > 1.2
    np.testing.assert_allclose(fast, ref, atol=1e-5)


def _grasps(rng, n, positions, normals_out):
    idx = np.stack([rng.choice(len(positions), 3, replace=False) for _ in range(n)])
    return idx


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_no_triple_with_force_closure_is_ruled_out(mu):
    """On a box, a sphere cap and a random cloud: every triple may_close rules out has ε = 0,
    and it rules out a good share of them (the filter is worth its time)."""
    rng = np.random.default_rng(int(10 * mu))
    box = trimesh.creation.box(extents=(0.08, 0.05, 0.2))
    p_box, f = trimesh.sample.sample_surface(box, 300, seed=1)
    n_box = box.face_normals[f]
    z = rng.uniform(-0.3, 1.0, 300)
    phi = rng.uniform(0, 2 * np.pi, 300)
    n_cap = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
    n_rand = _unit(rng.normal(size=(300, 3)))
    beyond = 0
    for pos, nrm in ((p_box, n_box), (0.05 * n_cap, n_cap), (rng.normal(size=(300, 3)) * 0.05,
                                                              n_rand)):
        idx = _grasps(rng, 2000, pos, nrm)
        w = cone_wrenches(pos[idx].reshape(-1, 3), -nrm[idx].reshape(-1, 3), pos.mean(0), 0.1,
                          mu, 8).reshape(len(idx), 3, 8, 6)
        eps = epsilon(w)
        maybe = may_close(-nrm[idx], mu)
        assert not (eps[~maybe] > 0).any()
        assert (~maybe).sum() > 50 and (eps > 0).any()
        in_plane = plane_may_close(pos[idx], -nrm[idx], mu)
        assert not (eps[~in_plane] > 0).any()
        beyond += int((~in_plane & maybe).sum())
    # on the box and the random cloud the plane test rules out most triples the cap test keeps
    # (on a sphere, whose normals point from its centre, none)
    assert beyond > 500


def test_grasp_quality_rules_out_by_the_units_normals():
    pos = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0.1, 0.1, 1]])
    q = GraspQuality(pos, pos / np.linalg.norm(pos, axis=1, keepdims=True), np.zeros(3), 1.0,
                     mu=0.5)
    # two antipodal contacts and a third: may close; three on one side: cannot
    np.testing.assert_array_equal(q.may_close(np.array([[0, 1, 2], [0, 2, 3]])), [True, False])
    assert q.evaluations == 0


def _plane_reference(points, inward, mu, steps=3600):
    """One triple, by the definition: every cone about an inward normal (half-angle atan μ)
    holds a direction in the points' plane, found by sweeping the plane's directions."""
    p = np.asarray(points, float)
    axis = np.cross(p[1] - p[0], p[2] - p[0])
    if np.linalg.norm(axis) <= 1e-9 * np.linalg.norm(p[1] - p[0]) * np.linalg.norm(p[2] - p[0]):
        return True
    u = _unit(p[1] - p[0])
    v = _unit(np.cross(_unit(axis), u))
    t = np.linspace(0, 2 * np.pi, steps, endpoint=False)
    d = np.cos(t)[:, None] * u + np.sin(t)[:, None] * v
    half = np.arctan(mu)
    return all(np.arccos(np.clip(d @ _unit(n), -1, 1)).min() <= half for n in inward)


def test_plane_may_close_equals_its_definition_on_random_triples():
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(300, 3, 3)) * 0.05
    nrm = _unit(rng.normal(size=(300, 3, 3)))
    # normals near the plane too, so both verdicts are common
    axis = _unit(np.cross(pts[:, 1] - pts[:, 0], pts[:, 2] - pts[:, 0]))
    nrm[::2] = _unit(nrm[::2] - 0.9 * np.einsum("bi,bki->bk", axis[::2], nrm[::2])[..., None]
                     * axis[::2, None])
    tilt = np.abs(np.einsum("bi,bki->bk", axis, nrm)).max(1)
    clear = np.abs(tilt - np.sin(np.arctan(0.5))) > 1e-3  # away from the boundary's grid error
    fast = plane_may_close(pts, nrm, 0.5)
    ref = np.array([_plane_reference(p, n, 0.5) for p, n in zip(pts, nrm, strict=True)])
    assert 30 < fast[clear].sum() < clear.sum() - 30
    np.testing.assert_array_equal(fast[clear], ref[clear])


def test_three_contacts_on_a_thin_plate_cannot_close_but_on_its_rim_may():
    """Two pads on a 4 mm plate's top and one under it: every normal is nearly perpendicular to
    the contacts' plane (ruled out); three on the rim of a disc, normals in its plane: kept,
    and so are collinear contacts, which have no plane."""
    top_bottom = np.array([[[0.0, 0, 0.002], [0.05, 0.02, 0.002], [0.02, 0.04, -0.002]]])
    normals = np.array([[[0, 0, -1.0], [0, 0, -1], [0, 0, 1]]])
    assert not plane_may_close(top_bottom, normals, 0.5)[0]
    phi = np.array([0.0, 2.1, 4.2])
    rim = np.stack([0.1 * np.cos(phi), 0.1 * np.sin(phi), np.zeros(3)], 1)[None]
    assert plane_may_close(rim, -rim / 0.1, 0.5)[0]
    line = np.array([[[0.0, 0, 0], [0.01, 0, 0], [0.03, 0, 0]]])
    assert plane_may_close(line, normals, 0.5)[0]
    q = GraspQuality(top_bottom[0], -normals[0], np.zeros(3), 0.05, mu=0.5)
    assert not q.plane_may_close(np.array([[0, 1, 2]]))[0] and q.evaluations == 0
