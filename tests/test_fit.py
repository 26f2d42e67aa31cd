"""The kinematic fit (fgs.hand.fit), the cloud clearance of check (c) and the complete code:
known answers from the hand's own FK, the scalar references, rigid-motion invariance."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.geometry.transforms import apply, make_transform, random_rotation
from fgs.hand import fit as F
from fgs.hand import fit_model as M
from fgs.hand import load_hand
from fgs.hand.coupling import reachable_by_drive
from fgs.plan.collision import CloudClearance, clearance_reference
from fgs.reach.code import complete_code, complete_code_reference, contact_code
from fgs.reach.core import draw_postures

HAND = load_hand("barrett_bh8_282")
WN = 0.0057
STANDOFF = 0.0005


def _touching(rng, b):
    """B drive-reachable postures (palm = object frame), surface coordinates, and the contacts
    they touch (finger point minus the standoff along the outward object normal)."""
    h = M.FitHand(HAND, 0.00575)
    q = draw_postures(HAND, rng, b)
    surf = rng.uniform(0.0, h.s_max, (b, 3))
    x = M.state_from_joints(h, q, surf)
    x[:, M.AC] = rng.uniform(-0.005, 0.005, (b, 3))
    geo = M.geometry(h, x, np.repeat(np.eye(3)[None], b, 0), np.zeros((b, 3)))
    normals_out = -geo.nrm
    contacts = geo.pts - STANDOFF * normals_out
    return h, x, geo, contacts, normals_out


def test_residual_matches_the_scalar_reference():
    rng = np.random.default_rng(1)
    h, x, _, contacts, m = _touching(rng, 6)
    palm = make_transform(random_rotation(rng), rng.normal(0, 0.05, 3))
    b = len(x)
    rot, trans = np.repeat(palm[None, :3, :3], b, 0), np.repeat(palm[None, :3, 3], b, 0)
    x = x + np.r_[np.zeros(6), rng.normal(0, 0.05, 13)]
    x = h.project(x)
    geo = M.geometry(h, x, rot, trans)
    res = M.residual(geo.pts, geo.nrm, contacts + STANDOFF * m, m, WN).reshape(b, 18)
    q = h.joints(x)
    for i in range(b):
        ref = F.residual_reference(HAND, contacts[i], m[i], palm, q[i], x[i, M.S], x[i, M.AC],
                                   normal_weight=WN, standoff=STANDOFF)
        np.testing.assert_allclose(res[i], ref, atol=1e-12)


def test_analytic_jacobian_matches_central_differences():
    rng = np.random.default_rng(2)
    h, x, _, contacts, m = _touching(rng, 8)
    b = len(x)
    # Keep s off the face/tip seam, where the line's curvature jumps.
    x[:, M.S] = np.where(np.abs(x[:, M.S] - h.length) < 2e-3, h.length - 5e-3, x[:, M.S])
    rot, trans = np.repeat(np.eye(3)[None], b, 0), rng.normal(0, 0.02, (b, 3))
    target = contacts + STANDOFF * m
    pivot = target.mean(1)
    jac = M.jacobian(h, M.geometry(h, x, rot, trans), pivot, WN)
    eps = 1e-6
    for k in range(M.N_VARS):
        d = np.zeros(M.N_VARS)
        d[k] = eps
        r = []
        for sign in (1, -1):
            dk = sign * d
            rr = M.rotvec(np.repeat(dk[None, :3], b, 0))
            t2 = np.einsum("nij,nj->ni", rr, trans - pivot) + pivot + dk[3:6]
            xx = x.copy()
            xx[:, 6:] += dk[6:]
            g = M.geometry(h, xx, rr @ rot, t2)
            r.append(M.residual(g.pts, g.nrm, target, m, WN).reshape(b, 18))
        np.testing.assert_allclose(jac[:, :, k], (r[0] - r[1]) / (2 * eps), atol=2e-6)


def _dense_step(jac, res, lam, held):
    """The damped Gauss-Newton step lm_step takes, from the dense 18 x 19 Jacobian: the
    shared rotation and translation damped by their diagonal's mean, the held variables
    removed from the system (step 0)."""
    jtj, g = jac.T @ jac, jac.T @ res
    d = np.diag(jtj).copy()
    d[M.W], d[M.T] = d[M.W].mean(), d[M.T].mean()
    a = jtj + lam * np.diag(d + 1e-9)
    free = ~held
    step = np.zeros(M.N_VARS)
    step[free] = -np.linalg.solve(a[np.ix_(free, free)], g[free])
    return step


@pytest.mark.parametrize("hold", [False, True])
def test_lm_step_matches_the_dense_solve(hold):
    from fgs.hand.fit_solve import lm_step, normal_equations

    rng = np.random.default_rng(5)
    h, x, _, contacts, m = _touching(rng, 6)
    b = len(x)
    x = h.project(x + np.r_[np.zeros(6), rng.normal(0, 0.05, 13)])
    rot, trans = np.repeat(np.eye(3)[None], b, 0), rng.normal(0, 0.02, (b, 3))
    target = contacts + STANDOFF * m
    pivot = target.mean(1)
    geo = M.geometry(h, x, rot, trans)
    res = M.residual(geo.pts, geo.nrm, target, m, WN)
    a, mat = normal_equations(M.blocks(h, geo, pivot, WN, res))
    lam = rng.uniform(1e-4, 1.0, b)
    held = rng.random((b, M.N_VARS)) < 0.3 if hold else np.zeros((b, M.N_VARS), bool)
    step = lm_step(a, mat, lam, held if hold else None)
    jac = M.jacobian(h, geo, pivot, WN)
    for i in range(b):
        ref = _dense_step(jac[i], res[i].reshape(18), lam[i], held[i])
        np.testing.assert_allclose(step[i], ref, rtol=1e-5, atol=1e-9 * np.abs(ref).max())
    if not hold:
        # the predicted decrease Nielsen's damping compares the actual one with: the linear
        # model's |r|² − |r + Jδ|² along the step
        same, pred = lm_step(a, mat, lam, predicted=True)
        np.testing.assert_array_equal(same, step)
        r = res.reshape(b, 18)
        model = (r ** 2).sum(1) - ((r + (jac @ step[..., None])[..., 0]) ** 2).sum(1)
        np.testing.assert_allclose(pred, model, rtol=1e-6)
        assert (pred > 0).all()


def test_held_variables_are_at_a_bound_pushed_outward():
    rng = np.random.default_rng(6)
    h, x, _, contacts, m = _touching(rng, 20)
    b = len(x)
    x = h.project(x + np.r_[np.zeros(6), rng.normal(0, 0.5, 13)])  # many at their bounds
    rot, trans = np.repeat(np.eye(3)[None], b, 0), np.zeros((b, 3))
    target = contacts + STANDOFF * m
    geo = M.geometry(h, x, rot, trans)
    res = M.residual(geo.pts, geo.nrm, target, m, WN)
    a, mat = F.normal_equations(M.blocks(h, geo, target.mean(1), WN, res))
    held = F._held(h, x, a, mat)
    g = M.jacobian(h, geo, target.mean(1), WN).transpose(0, 2, 1) @ res.reshape(b, 18, 1)
    g = g[..., 0]
    ex_hi = np.maximum(h.hi[h.dist] - h.ratio * x[:, M.PR], 0.0)
    upper = np.broadcast_to(h.x_hi, x.shape).copy()
    upper[:, M.EX] = ex_hi
    at_lo, at_hi = x <= h.x_lo, x >= upper
    assert held.any() and not held[:, :6].any()  # the palm is never bounded
    np.testing.assert_array_equal(held, (at_lo & (g > 0)) | (at_hi & (g < 0)))
    joints = F._held(h, x, a, mat, "joints")
    np.testing.assert_array_equal(joints[:, :M.S.start], held[:, :M.S.start])
    assert not joints[:, M.S.start:].any()


@pytest.mark.parametrize("hold, damping", [("none", "marquardt"), ("all", "marquardt"),
                                           ("none", "nielsen")])
def test_fit_recovers_known_postures_from_perturbed_seeds(hold, damping):
    rng = np.random.default_rng(3)
    b, s = 40, 3
    h, x, _, contacts, m = _touching(rng, b)
    q_true = h.joints(x)
    seeds_p = np.zeros((b, s, 4, 4))
    for i in range(b):
        for j in range(s):
            seeds_p[i, j] = make_transform(M.rotvec(rng.normal(0, 0.1, (1, 3)))[0],
                                           rng.normal(0, 0.01, 3))
    seeds_q = q_true[:, None] + rng.normal(0, 0.1, (b, s, 8))
    fit = F.fit_hand(HAND, contacts, m, seeds_p, seeds_q, np.repeat(x[:, None, M.S], s, 1),
                     normal_weight=WN, standoff=STANDOFF, hold=hold, damping=damping)
    ok = fit.feasible(0.001, np.radians(2.0))
    assert ok.mean() >= 0.9
    assert np.median(fit.position_error) < 1e-4
    # Every fitted posture is one the drive can produce (limits, coupling with breakaway).
    assert reachable_by_drive(HAND, fit.joints, tol=1e-7).all()
    # The recorded points are where FK puts the recorded local points.
    frames = fit.palm2obj[:, None] @ HAND.fk(fit.joints).link_frames
    for f, link in enumerate(HAND.pad_links):
        p = np.einsum("bij,bj->bi", frames[:, link, :3, :3], fit.local_points[:, f]) \
            + frames[:, link, :3, 3]
        np.testing.assert_allclose(p, fit.points[:, f], atol=1e-12)


@pytest.mark.parametrize("hold, damping", [("none", "marquardt"), ("joints", "marquardt"),
                                           ("all", "marquardt"), ("none", "nielsen")])
def test_the_compiled_engine_fits_as_the_numpy_engine(hold, damping):
    # Seeds far enough off (0.3 rad, 3 cm) that the fits take many steps, refused ones among
    # them, and stop by every rule; a prune with a penalty ranks some seeds last.
    rng = np.random.default_rng(5)
    b, s = 30, 6
    h, x, _, contacts, m = _touching(rng, b)
    seeds_p = np.stack([np.stack([make_transform(M.rotvec(rng.normal(0, 0.3, (1, 3)))[0],
                                                 rng.normal(0, 0.03, 3)) for _ in range(s)])
                        for _ in range(b)])
    seeds_q = h.joints(x)[:, None] + rng.normal(0, 0.3, (b, s, 8))

    def penalty(palm, joints):
        return (palm[:, 2, 3] > 0.01).astype(float)

    fits = {e: F.fit_hand(HAND, contacts, m, seeds_p, seeds_q, normal_weight=WN,
                          standoff=STANDOFF, hold=hold, damping=damping, keep=2,
                          prune_penalty=penalty, best=False, engine=e)
            for e in ("numpy", "compiled")}
    a, c = fits["numpy"], fits["compiled"]
    assert a.cost.max() > 1e-4 > 1e-12 > a.cost.min()  # the batch spans converged and not
    # the same fits to round-off: the engines sum in different orders, nothing else differs
    np.testing.assert_allclose(c.cost, a.cost, rtol=1e-5, atol=1e-15)
    np.testing.assert_allclose(c.joints, a.joints, atol=1e-6)
    np.testing.assert_allclose(c.palm2obj, a.palm2obj, atol=1e-7)
    np.testing.assert_allclose(c.surface, a.surface, atol=1e-8)
    np.testing.assert_array_equal(c.on_tip, a.on_tip)
    assert reachable_by_drive(HAND, c.joints, tol=1e-7).all()


@pytest.mark.parametrize("iterations", [0, 1, 3, 5])
def test_the_engines_agree_on_short_fits(iterations):
    # no prune within one iteration, the prune at the first of 5; 0 iterations: the seeds
    rng = np.random.default_rng(7)
    h, x, _, contacts, m = _touching(rng, 6)
    seeds_q = h.joints(x)[:, None] + rng.normal(0, 0.2, (6, 4, 8))
    seeds_p = np.repeat(np.repeat(np.eye(4)[None, None], 6, 0), 4, 1)
    fits = [F.fit_hand(HAND, contacts, m, seeds_p, seeds_q, iterations=iterations, keep=2,
                       best=False, engine=e) for e in ("numpy", "compiled")]
    np.testing.assert_allclose(fits[1].cost, fits[0].cost, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(fits[1].joints, fits[0].joints, atol=1e-9)


def test_warming_the_kernel_compiles_what_the_fit_calls():
    from fgs.hand import fit_kernel

    fit_kernel.warm()
    assert fit_kernel.warm() == 0.0  # once per process
    rng = np.random.default_rng(6)
    h, x, _, contacts, m = _touching(rng, 3)
    seeds_q = h.joints(x)[:, None] + rng.normal(0, 0.05, (3, 2, 8))
    F.fit_hand(HAND, contacts, m, np.repeat(np.repeat(np.eye(4)[None, None], 3, 0), 2, 1),
               seeds_q, keep=1, prune_penalty=lambda p, j: np.zeros(len(p)))
    # the same argument types: no second specialisation compiled inside a timed round
    assert len(fit_kernel.iterate.signatures) == 1


def test_fit_is_equivariant_under_a_rigid_motion_of_the_object():
    rng = np.random.default_rng(4)
    b, s = 10, 2
    h, x, _, contacts, m = _touching(rng, b)
    seeds_q = h.joints(x)[:, None] + rng.normal(0, 0.05, (b, s, 8))
    seeds_p = np.repeat(np.repeat(np.eye(4)[None, None], b, 0), s, 1)
    a = F.fit_hand(HAND, contacts, m, seeds_p, seeds_q, normal_weight=WN, standoff=STANDOFF)
    t = make_transform(random_rotation(rng), rng.normal(0, 0.1, 3))
    moved = F.fit_hand(HAND, apply(t, contacts), m @ t[:3, :3].T, t @ seeds_p, seeds_q,
                       normal_weight=WN, standoff=STANDOFF)
    # The residuals match; the postures may not (19 variables, 18 residuals: a fit that reaches
    # zero error can drift along the solution set differently in the two frames).
    np.testing.assert_allclose(moved.position_error, a.position_error, atol=1e-6)
    np.testing.assert_allclose(moved.normal_error, a.normal_error, atol=1e-5)


@pytest.mark.parametrize("option, value", [("damping", "newton"), ("engine", "fortran"),
                                           ("hold", "some")])
def test_an_unknown_solver_option_is_refused(option, value):
    rng = np.random.default_rng(4)
    _, x, _, contacts, m = _touching(rng, 2)
    with pytest.raises(ValueError, match=option):
        F.fit_hand(HAND, contacts, m, np.repeat(np.eye(4)[None, None], 2, 0),
                   np.zeros((2, 1, 8)), **{option: value})


def test_unreachable_contacts_give_large_errors_not_a_crash():
    # Three contacts 40 cm apart: no posture of a 30 cm hand touches them all.
    contacts = np.array([[[0.2, 0, 0], [-0.2, 0, 0], [0, 0.35, 0]]])
    m = -contacts / np.linalg.norm(contacts, axis=-1, keepdims=True) * -1
    seeds_q = np.zeros((1, 2, 8))
    seeds_p = np.repeat(np.eye(4)[None, None], 2, 1)
    fit = F.fit_hand(HAND, contacts, m, seeds_p, seeds_q)
    assert np.isfinite(fit.position_error).all()
    assert fit.position_error.max() > 0.02
    assert not fit.feasible(0.002, np.radians(20))[0]


def test_surface_of_inverts_the_contact_line():
    h = M.FitHand(HAND, 0.00575)
    s = np.linspace(0, h.s_max, 25)
    lp, *_ = h.line(s, np.zeros_like(s))
    np.testing.assert_allclose(F.surface_of(HAND, lp), s, atol=1e-12)


# --- check (c): clearance against the whole cloud -------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_cloud_clearance_matches_the_reference_within_reach(seed):
    rng = np.random.default_rng(seed)
    q = draw_postures(HAND, rng, 3)
    frames = HAND.fk(q).link_frames
    cloud = rng.uniform(-0.12, 0.12, (4000, 3)) + [0, 0, 0.1]
    cc = CloudClearance(HAND, cloud, reach=0.004)
    got = cc(frames)
    for i in range(3):
        ref = clearance_reference(HAND, cloud, frames[i])
        near = ref <= 0.004
        np.testing.assert_allclose(got[i][near], ref[near], atol=1e-12)
        assert np.isinf(got[i][~near]).all()


def test_cloud_clearance_sees_a_plane_through_the_palm():
    # A dense plane at the palm's mid height cuts the palm: a negative clearance of the palm.
    g = np.linspace(-0.1, 0.1, 201)
    cloud = np.stack(np.meshgrid(g, g, [0.05]), -1).reshape(-1, 3)
    frames = HAND.fk(np.zeros((1, 8))).link_frames
    clear = CloudClearance(HAND, cloud, reach=0.003)(frames)[0]
    assert clear[0] < -0.005
    high = CloudClearance(HAND, cloud + [0, 0, 0.3], reach=0.003)(frames)[0]
    assert np.isinf(high).all()


# --- the complete code -------------------------------------------------------------------------
def test_complete_code_is_rigid_invariant_and_matches_its_reference():
    rng = np.random.default_rng(5)
    p = rng.normal(0, 0.05, (20, 3, 3))
    n = rng.normal(size=(20, 3, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    code = complete_code(p, n)
    for i in range(3):
        np.testing.assert_allclose(code[i], complete_code_reference(p[i], n[i]), atol=1e-12)
    t = make_transform(random_rotation(rng), rng.normal(0, 1, 3))
    np.testing.assert_allclose(complete_code(apply(t, p), n @ t[:3, :3].T), code, atol=1e-10)
    # The distances are the paper code's.
    np.testing.assert_allclose(code[:, :3], contact_code(p, n)[:, :3])


def test_complete_code_tells_apart_sets_the_paper_code_confuses():
    # Turning every normal by the same rotation about the triangle's normal keeps all pairwise
    # normal differences (the paper's code) but changes each normal's angle to the triangle.
    p = np.array([[0.0, 0, 0], [0.08, 0, 0], [0.04, 0.07, 0]])
    n = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0.0, 1.0, 0]])
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    n2 = n @ rz.T
    np.testing.assert_allclose(contact_code(p, n), contact_code(p, n2), atol=1e-12)
    assert np.linalg.norm(complete_code(p, n) - complete_code(p, n2)) > 1.0


def test_touch_angle_flags_a_finger_lying_on_a_second_face():
    # A distal link lying flat on the plane z = 0 touches points whose normal is +z; a second,
    # perpendicular face (normal +x) that the link also grazes makes the angle 90 degrees.
    q = np.zeros((1, 8))
    frames = HAND.fk(q).link_frames
    link = HAND.pad_links[2]
    face = frames[0, link] @ HAND.pad.face2link
    centre = face[:3, :3] @ np.array([HAND.pad.centre_u, HAND.pad.offset, 0]) + face[:3, 3]
    n_pad = face[:3, 1]
    g = np.linspace(-0.03, 0.03, 61)
    t1 = np.cross(n_pad, [1.0, 0, 0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n_pad, t1)
    plane = centre + 0.0003 * n_pad + g[:, None, None] * t1 + g[None, :, None] * t2
    plane = plane.reshape(-1, 3)
    normals = np.repeat(-n_pad[None], len(plane), 0)
    cc = CloudClearance(HAND, plane, reach=0.002, normals=normals)
    want = -n_pad[None, None].repeat(3, 1)
    ang = cc.touch_angle(frames, HAND.pad_links, want, 0.0006)
    assert ang[0, 2] < 1e-6
    tilted = normals.copy()
    tilted[: len(plane) // 2] = t1  # half of the touched patch faces another way
    ang = CloudClearance(HAND, plane, reach=0.002, normals=tilted).touch_angle(
        frames, HAND.pad_links, want, 0.0006)
    assert ang[0, 2] == pytest.approx(np.pi / 2)
    assert ang[0, 0] == 0.0 and ang[0, 1] == 0.0  # the other fingers touch nothing
    # the far side of a thin sheet faces away from the finger: it does not count; a face
    # turned 60 degrees, still towards the finger, does
    back = normals.copy()
    back[: len(plane) // 2] = n_pad
    ang = CloudClearance(HAND, plane, reach=0.002, normals=back).touch_angle(
        frames, HAND.pad_links, want, 0.0006)
    assert ang[0, 2] < 1e-6
    # on a one-sided cloud (one view) such a point is observed surface seen from behind: it counts
    ang = CloudClearance(HAND, plane, reach=0.002, normals=back).touch_angle(
        frames, HAND.pad_links, want, 0.0006, back_faces=True)
    assert ang[0, 2] == pytest.approx(np.pi)
    side = normals.copy()
    side[: len(plane) // 2] = np.cos(np.radians(60)) * -n_pad + np.sin(np.radians(60)) * t1
    ang = CloudClearance(HAND, plane, reach=0.002, normals=side).touch_angle(
        frames, HAND.pad_links, want, 0.0006)
    assert ang[0, 2] == pytest.approx(np.radians(60))


def test_cloud_noise_sees_noise_not_curvature():
    from fgs.plan.checks import cloud_noise

    rng = np.random.default_rng(7)
    # A clean sphere of radius 5 cm sampled at ~2 mm: curvature only, no noise.
    v = rng.normal(size=(20000, 3))
    sphere = 0.05 * v / np.linalg.norm(v, axis=1, keepdims=True)
    assert cloud_noise(sphere) < 2e-5
    # A plane with 1 mm of noise along its normal: the estimate recovers it within 25 %.
    xy = rng.uniform(-0.15, 0.15, (20000, 2))
    plane = np.column_stack([xy, rng.normal(0, 0.001, len(xy))])
    assert cloud_noise(plane) == pytest.approx(0.001, rel=0.25)
    # The same noise on the sphere, along its normals.
    noisy = sphere + rng.normal(0, 0.001, (len(sphere), 1)) * sphere / 0.05
    assert cloud_noise(noisy) == pytest.approx(0.001, rel=0.35)


def test_the_damping_rules():
    ok = np.array([True, True, True, False, False])
    lam = np.full(5, 1e-2)
    nu = np.array([2.0, 2.0, 2.0, 2.0, 8.0])
    # Marquardt: x 0.3 accepted, x 10 refused; nu untouched
    new, nu_m = F._damping(ok, lam, nu)
    np.testing.assert_allclose(new, [3e-3, 3e-3, 3e-3, 0.1, 0.1])
    np.testing.assert_array_equal(nu_m, nu)
    # Nielsen: a step that did as the model said (rho = 1) divides by 3, one at half (rho = 0.5)
    # keeps lambda, one that barely helped (rho -> 0) doubles it; refusals multiply by nu, which
    # doubles, and an accepted step resets nu to 2
    rho = np.array([1.0, 0.5, 1e-12, -1.0, -1.0])
    new, nu_n = F._damping(ok, lam, nu, rho)
    np.testing.assert_allclose(new, [1e-2 / 3, 1e-2, 2e-2, 2e-2, 8e-2], rtol=1e-9)
    np.testing.assert_array_equal(nu_n, [2.0, 2.0, 2.0, 4.0, 16.0])
    # bounded
    assert F._damping(np.array([False]), np.array([5e8]), np.array([4.0]), np.array([0.0]))[0] \
        == 1e9


def test_the_final_check_hands_the_fit_its_damping_and_engine(reach_set):
    from fgs.config import load_config
    from fgs.plan.checks import FinalCheck

    for value in ("marquardt", "nielsen"):
        cfg = load_config(overrides=[f"plan.fit_damping={value}"])
        check = FinalCheck.from_config(reach_set, HAND, np.zeros((0, 3)), cfg.plan, cfg.quality)
        assert check.fit_kw["damping"] == value
    for value in ("compiled", "numpy"):
        cfg = load_config(overrides=[f"plan.fit_engine={value}"])
        check = FinalCheck.from_config(reach_set, HAND, np.zeros((0, 3)), cfg.plan, cfg.quality)
        assert check.fit_kw["engine"] == value
