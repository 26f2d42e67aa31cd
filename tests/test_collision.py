"""The deep-collision test of check (c): the distance grid's bounds and the counting test
against brute force."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from fgs.hand import load_hand
from fgs.plan.collision import CloudClearance, core_spheres
from fgs.plan.distance_grid import DistanceGrid
from fgs.reach.core import draw_postures

HAND = load_hand("barrett_bh8_282")


def _brute_distance(cloud: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.sqrt(((q[:, None] - cloud[None]) ** 2).sum(-1)).min(1)


@pytest.mark.parametrize("seed", [0, 1])
def test_distance_grid_brackets_the_true_distance(seed):
    rng = np.random.default_rng(seed)
    cloud = rng.normal(0.0, 0.03, (800, 3))
    grid = DistanceGrid(cloud, margin=0.02, voxels=50_000)
    # Queries inside the grid, near the cloud, and well outside it.
    q = np.concatenate([rng.uniform(-0.12, 0.12, (600, 3)), cloud[:200] + 0.004])
    lower, upper = grid.bounds(q)
    true = _brute_distance(cloud, q)
    assert (lower <= true).all() and (true <= upper).all()
    outside = ~((q >= grid.lo) & (q < grid.lo + grid.dims * grid.h)).all(1)
    assert outside.any() and (true[outside] > grid.margin).all()
    # The band is at most the promised width inside the grid, and narrower near voxel centres.
    width = (upper - lower)[~outside]
    assert (width <= 2 * grid.slack + 1e-12).all() and width.min() < 1.5 * grid.slack


@pytest.mark.parametrize("seed", [0, 1])
def test_refined_bounds_bracket_the_true_distance_and_are_narrower(seed):
    rng = np.random.default_rng(seed)
    cloud = rng.normal(0.0, 0.03, (800, 3))
    grid = DistanceGrid(cloud, margin=0.02, voxels=50_000, tree=cKDTree(cloud))
    q = np.concatenate([rng.uniform(-0.12, 0.12, (600, 3)), cloud[:200] + 0.004])
    true = _brute_distance(cloud, q)
    inside = ((q >= grid.lo) & (q < grid.lo + grid.dims * grid.h)).all(1)
    # asked twice, in two halves: the second call reads the centres the first computed
    first, second = np.arange(len(q)) < 400, np.arange(len(q)) >= 400
    lo1, up1 = grid.refine(q[first])
    lo2, up2 = grid.refine(q[second])
    lower, upper = np.r_[lo1, lo2], np.r_[up1, up2]
    assert (lower <= true).all() and (true <= upper).all()
    assert np.isinf(upper[~inside]).all() and (lower[~inside] == 0).all()
    coarse = np.subtract(*grid.bounds(q)[::-1])[inside]
    fine = (upper - lower)[inside]
    # d(c) ± |q − c|: at most the voxel's diagonal wide, and never wider than bounds()
    assert (fine <= grid.h * np.sqrt(3) + 1e-8).all() and (fine <= coarse + 1e-8).all()
    assert np.count_nonzero(~np.isnan(grid._centre)) <= inside.sum()
    plain = DistanceGrid(cloud, margin=0.02, voxels=50_000)
    assert all(np.array_equal(a, b) for a, b in zip(plain.refine(q), plain.bounds(q), strict=True))


def _deep_reference(cc: CloudClearance, link2obj: np.ndarray, links, depth) -> int:
    """The first link of ``links`` with a cloud point inside one of its core spheres, by brute
    force over every point, for ONE posture ``(n_links, 4, 4)``."""
    for li, d in zip(links, depth, strict=True):
        for shape_link, shape, _ in cc.shapes:
            if shape_link != li:
                continue
            centres, r = core_spheres(shape, float(d))
            if not len(centres):
                continue
            s2o = link2obj[li] @ shape.shape2link
            world = centres @ s2o[:3, :3].T + s2o[:3, 3]
            d2 = ((world[:, None] - cc.cloud[None]) ** 2).sum(-1)  # the closed ball, squared
            if (d2 <= r * r).any():
                return li
    return -1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_deep_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    q = draw_postures(HAND, rng, 12)
    frames = HAND.fk(q).link_frames
    # The hands moved about a sparse blob of points: some collide (palm or fingers), some not.
    frames[:, :, :3, 3] += rng.uniform(-0.15, 0.15, (12, 1, 3))
    cloud = rng.normal(0.0, 0.04, (400, 3))
    cc = CloudClearance(HAND, cloud)
    links = np.arange(HAND.n_links)
    depth = np.where(rng.random(HAND.n_links) < 0.5, 0.001, 0.0)
    got = cc.deep(frames, links, depth)
    want = np.array([_deep_reference(cc, f, links, depth) for f in frames])
    np.testing.assert_array_equal(got, want)
    assert (want >= 0).any() and (want < 0).any()
    # Without the first link (plates last) the same postures are found, each at a deep link.
    some = cc.deep(frames, links, depth, first=False)
    np.testing.assert_array_equal(some >= 0, want >= 0)
    for i in np.flatnonzero(some >= 0):
        k = list(links).index(some[i])
        assert _deep_reference(cc, frames[i], links[k:k + 1], depth[k:k + 1]) == some[i]
    # A posture found deep really has a cloud point that deep inside that link.
    clear = cc(frames)
    for i in np.flatnonzero(got >= 0):
        assert clear[i, got[i]] < -depth[list(links).index(got[i])]


class _CountingTree:
    """A kd-tree that counts the points it is asked about."""

    def __init__(self, tree):
        self.tree, self.asked = tree, 0

    def query(self, x, **kw):
        self.asked += len(x)
        return self.tree.query(x, **kw)


def test_deep_settles_most_spheres_on_the_grid_and_asks_the_tree_in_the_band():
    rng = np.random.default_rng(4)
    q = draw_postures(HAND, rng, 16)
    frames = HAND.fk(q).link_frames
    frames[:, :, :3, 3] += rng.uniform(-0.1, 0.1, (16, 1, 3))
    cloud = rng.normal(0.0, 0.03, (20_000, 3))  # dense: spheres deep inside, outside and between
    cc = CloudClearance(HAND, cloud)
    links, depth = np.arange(HAND.n_links), np.zeros(HAND.n_links)
    grid = cc.distance_grid()
    tested = []
    bounds = grid.bounds
    grid.bounds = lambda pts: (tested.append(len(pts)), bounds(pts))[1]
    cc.tree = _CountingTree(cc.tree)
    got = cc.deep(frames, links, depth)
    want = np.array([_deep_reference(cc, f, links, depth) for f in frames])
    np.testing.assert_array_equal(got, want)
    assert (got >= 0).any() and (got < 0).any()
    assert 0 < cc.tree.asked < 0.5 * sum(tested)


def test_deep_counts_a_point_exactly_on_the_sphere():
    # The closed ball of the count it replaced: a point at distance r is inside.
    frames = HAND.fk(np.zeros((1, 8))).link_frames
    li, shape, _ = next(x for x in CloudClearance(HAND, np.zeros((1, 3))).shapes
                        if len(core_spheres(x[1])[0]))
    centres, r = core_spheres(shape)
    s2o = frames[0, li] @ shape.shape2link
    centre = centres[0] @ s2o[:3, :3].T + s2o[:3, 3]
    links = np.array([li])
    for direction in np.eye(3):
        on = centre + r * direction
        cc = CloudClearance(HAND, on[None])
        expected = _deep_reference(cc, frames[0], links, np.zeros(1))
        assert cc.deep(frames, links, np.zeros(1))[0] == expected


# --- the clearance to the surface between the points (tangent discs) ----------------------------
def _shapes_of_each_type():
    from fgs.hand.model import Shape

    rng = np.random.default_rng(3)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, [0.01, -0.02, 0.03]
    return [Shape("box", pose, size=(0.02, 0.05, 0.008)),
            Shape("cylinder", pose, radius=0.007, length=0.04),
            Shape("sphere", pose, radius=0.009)]


def test_support_matches_the_farthest_surface_point():
    from fgs.hand.shapes import support

    rng = np.random.default_rng(4)
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    box, cyl, sph = _shapes_of_each_type()
    corners = np.stack(np.meshgrid(*[[-s / 2, s / 2] for s in box.size], indexing="ij"),
                       -1).reshape(-1, 3)
    np.testing.assert_allclose(support(box, u), (u @ corners.T).max(1), atol=1e-12)
    t = np.linspace(0, 2 * np.pi, 20001)
    rims = np.concatenate([np.stack([cyl.radius * np.cos(t), cyl.radius * np.sin(t),
                                     np.full_like(t, z)], 1) for z in (-cyl.length / 2, cyl.length / 2)])
    np.testing.assert_allclose(support(cyl, u), (u @ rims.T).max(1), atol=1e-6)
    np.testing.assert_allclose(support(sph, u), sph.radius)


def test_patch_clearance_sees_a_face_between_its_points():
    # A sparse grid (4 mm) of the plane z = 0, normals +z, and one link: a cylinder (r 5 mm)
    # lying along x with its lowest line 0.9 mm above the plane, halfway between two rows of
    # points. Every point is more than 1 mm from it (1.23 mm), but the plane is 0.9 mm away,
    # and the points' tangent discs (radius = the spacing) say so.
    from types import SimpleNamespace

    from fgs.hand.model import Shape
    from fgs.plan.collision import clearance_reference
    from fgs.plan.distance_grid import cloud_spacing

    g = np.arange(-0.1, 0.1, 0.004)
    plane = np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3)
    normals = np.tile([0.0, 0.0, 1.0], (len(plane), 1))
    along_x = np.eye(4)
    along_x[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # the shape's z axis along x
    hand = SimpleNamespace(n_links=1, links=[SimpleNamespace(
        shapes=[Shape("cylinder", along_x, radius=0.005, length=0.04)])])
    posed = np.eye(4)[None]
    posed[0, :3, 3] = [0.0, 0.002, 0.0059]
    spacing = cloud_spacing(plane)
    assert spacing == pytest.approx(0.004)
    pts_only = CloudClearance(hand, plane, reach=0.003)(posed[None])[0]
    cc = CloudClearance(hand, plane, reach=0.003, normals=normals, patch=spacing)
    disc = cc(posed[None])[0]
    assert pts_only[0] == pytest.approx(np.hypot(0.002, 0.0059) - 0.005, abs=1e-12)
    assert disc[0] == pytest.approx(0.0009, abs=1e-12)
    # never farther than the points, never nearer than the points less the radius
    tilted = posed.copy()
    tilted[0, :3, :3] = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))[0]
    for frames in (posed, tilted):
        a = CloudClearance(hand, plane, reach=0.01)(frames[None])[0]
        b = CloudClearance(hand, plane, reach=0.01, normals=normals, patch=spacing)(frames[None])[0]
        assert a[0] - spacing - 1e-12 <= b[0] <= a[0] + 1e-12
        np.testing.assert_allclose(b, clearance_reference(hand, plane, frames, normals, spacing),
                                   atol=1e-12)
    # the links it is told to measure to the points stay as they were
    np.testing.assert_array_equal(cc(posed[None], surface=[])[0], pts_only)


def _one_link_hand(shape):
    from types import SimpleNamespace

    return SimpleNamespace(n_links=1, links=[SimpleNamespace(shapes=[shape])])


def test_patch_clearance_of_a_sphere_between_sparse_points():
    # A sphere (r 5 mm) 0.5 mm above a 4 mm grid, over the middle of a cell: its nearest points
    # lie 2.83 mm aside, farther than radius + reach from its centre; the discs around them are
    # 0.5 mm away. The tree must gather points out to radius + reach + patch to see that.
    from fgs.hand.model import Shape

    g = np.arange(-0.04, 0.04, 0.004)
    plane = np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3)
    normals = np.tile([0.0, 0.0, 1.0], (len(plane), 1))
    hand = _one_link_hand(Shape("sphere", np.eye(4), radius=0.005))
    posed = np.eye(4)[None, None].copy()
    posed[0, 0, :3, 3] = [0.002, 0.002, 0.0055]
    assert np.isinf(CloudClearance(hand, plane, reach=0.001)(posed)[0, 0])
    disc = CloudClearance(hand, plane, reach=0.001, normals=normals, patch=0.004)(posed)[0, 0]
    assert disc == pytest.approx(0.0005, abs=1e-12)


def test_patch_clearance_sees_the_near_face_of_a_thin_plate_only():
    # A plate 1 mm thick (faces z = 0, normals +z, and z = -1 mm, normals -z), 2 mm spacing; a
    # cylinder lying 1.5 mm above the top face is 2.5 mm from the bottom face's plane, not
    # nearer: the far face's discs do not pull the clearance below the near face's 1.5 mm.
    from fgs.hand.model import Shape

    g = np.arange(-0.05, 0.05, 0.002)
    top = np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3)
    cloud = np.concatenate([top, top - [0.0, 0.0, 0.001]])
    normals = np.concatenate([np.tile([0.0, 0.0, 1.0], (len(top), 1)),
                              np.tile([0.0, 0.0, -1.0], (len(top), 1))])
    along_x = np.eye(4)
    along_x[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    hand = _one_link_hand(Shape("cylinder", along_x, radius=0.005, length=0.04))
    posed = np.eye(4)[None, None].copy()
    posed[0, 0, :3, 3] = [0.0, 0.001, 0.0065]
    disc = CloudClearance(hand, cloud, reach=0.003, normals=normals, patch=0.002)(posed)[0, 0]
    assert disc == pytest.approx(0.0015, abs=1e-12)


@pytest.mark.parametrize("kind", ["box", "cylinder", "sphere"])
def test_patch_distance_is_a_lower_bound_on_a_densely_sampled_disc(kind):
    from fgs.hand.shapes import sd_shape
    from fgs.plan.collision import _patch_distance

    box, cyl, sph = _shapes_of_each_type()
    shape = {"box": box, "cylinder": cyl, "sphere": sph}[kind]
    rng = np.random.default_rng(7)
    patch = 0.003
    r_disc = np.sqrt(rng.random(400)) * patch
    t = rng.random(400) * 2 * np.pi
    s2o = shape.shape2link  # the shape posed at its link frame = the object frame

    def to_local(p):
        return (p - s2o[:3, 3]) @ s2o[:3, :3]

    for _ in range(60):
        c = rng.normal(0, 0.02, 3)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        disc = c + r_disc[:, None] * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
        local, n_local = to_local(c[None]), (n @ s2o[:3, :3])[None]
        bound = _patch_distance(shape, local, n_local, sd_shape(shape, local), patch)[0]
        assert bound <= sd_shape(shape, to_local(disc)).min() + 1e-12


@pytest.mark.parametrize("seed", [0, 1])
def test_touch_points_are_the_nearest_cloud_points_to_each_distal_link(seed):
    """Per posture and distal link: the cloud point with the smallest signed distance to the
    link's shapes among those within the touch distance, and its normal (brute force)."""
    from fgs.plan.collision import sd_shape

    rng = np.random.default_rng(seed)
    q = draw_postures(HAND, rng, 10)
    frames = HAND.fk(q).link_frames
    frames[:, :, :3, 3] += rng.uniform(-0.1, 0.1, (10, 1, 3))
    cloud = rng.normal(0.0, 0.04, (3000, 3))
    normals = rng.normal(size=(3000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cc = CloudClearance(HAND, cloud, normals=normals)
    touch = 0.004
    pts, nrm = cc.touch_points(frames, HAND.pad_links, touch)
    found = 0
    for b in range(len(frames)):
        for f, li in enumerate(HAND.pad_links):
            d = np.full(len(cloud), np.inf)
            for shape in HAND.links[li].shapes:
                s2o = frames[b, li] @ shape.shape2link
                local = (cloud - s2o[:3, 3]) @ s2o[:3, :3]
                d = np.minimum(d, sd_shape(shape, local))
            if d.min() > touch:
                assert np.isnan(pts[b, f]).all() and np.isnan(nrm[b, f]).all()
                continue
            found += 1
            i = int(np.argmin(d))
            np.testing.assert_allclose(pts[b, f], cloud[i])
            np.testing.assert_allclose(nrm[b, f], normals[i])
    assert found > 0
