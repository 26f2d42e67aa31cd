"""Synthetic grasp cases with known answers, for tests and benchmarks (pure numpy + trimesh).

Each case is an object mesh and a :class:`fgs.realize.core.Hypothesis` built the way the planner
builds one: pick a hand configuration, take its pad centres (FK) as contacts on an object that
fits them, and align the palm with :func:`fgs.geometry.transforms.fit_rigid` of pad centres and
normals onto contacts and inward normals. ``joint_error`` perturbs the hypothesis' joints, as a
nearest reachability sample would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.optimize import minimize_scalar

from fgs.geometry.transforms import fit_rigid
from fgs.realize.core import Hypothesis


@dataclass(frozen=True)
class Case:
    """vertices (v,3) m, faces (f,3): the object, object frame; hypothesis; exact joints (8,)
    and palm2obj (4,4) that realize the contacts; ``name``."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    hypothesis: Hypothesis
    joints: np.ndarray
    palm2obj: np.ndarray


def _coupled(hand, spread: float, proximal: float) -> np.ndarray:
    from fgs.hand.coupling import coupled_joints

    return coupled_joints(hand, np.array([spread]), np.full((1, 3), proximal))[0]


def _pads(hand, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pose = hand.fk(q[None])
    return pose.pad_centres[0], pose.pad_normals[0]


def _hypothesis(hand, q, contacts, normals, joint_error, rng) -> tuple[Hypothesis, np.ndarray]:
    pc, pn = _pads(hand, q)
    palm2obj = fit_rigid(pc, contacts, pn, -normals)
    q_h = q.copy()
    if joint_error > 0:
        noise = rng.uniform(-joint_error, joint_error, size=q.shape)
        noise[list(hand.spread_joints)] = noise[hand.spread_joints[0]]
        q_h = hand.clip(q + noise)
    return Hypothesis(contacts, normals, palm2obj, q_h), palm2obj


def box_case(hand, *, depth: float = 0.06, height: float = 0.03, joint_error: float = 0.0,
             rng: np.random.Generator | None = None) -> Case:
    """F1 and F2 side by side (spread 0) against one face of a box, F3 against the opposite.

    The coupled proximal angle is chosen so that the pads are parallel (normals horizontal);
    the box (``depth`` along x, the pad gap along y, ``height`` along z) is centred on the
    object origin with its two faces through the pad centres.
    """
    rng = rng or np.random.default_rng(0)
    res = minimize_scalar(lambda p: abs(_pads(hand, _coupled(hand, 0.0, p))[1][:, 2]).sum(),
                          bounds=(0.2, 1.2), method="bounded", options={"xatol": 1e-10})
    q = _coupled(hand, 0.0, float(res.x))
    pc, pn = _pads(hand, q)
    centre = pc.mean(0)
    centre[1] = 0.5 * (pc[0, 1] + pc[2, 1])
    width = abs(pc[2, 1] - pc[0, 1])
    box = trimesh.creation.box((depth, width, height))
    contacts = pc - centre
    normals = np.zeros((3, 3))
    normals[:, 1] = np.sign(contacts[:, 1])
    hyp, palm2obj = _hypothesis(hand, q, contacts, normals, joint_error, rng)
    return Case("box", np.asarray(box.vertices), np.asarray(box.faces), hyp, q, palm2obj)


def crease_case(hand) -> Case:
    """The posture and contacts of :func:`box_case` on a prism along x whose cross-section is
    a rhombus with corners at the pads (y = ±gap/2) and at z = ±height/2, so each pad rests on
    an edge of it (a crease of the mesh) instead of a face: the contact normal there is the
    pad's (±y), while either face of the edge is far off it."""
    case = box_case(hand)
    half = np.ptp(case.vertices, axis=0) / 2
    yz = np.array([[half[1], 0.0], [0.0, half[2]], [-half[1], 0.0], [0.0, -half[2]]])
    pts = np.array([[x, y, z] for x in (-half[0], half[0]) for y, z in yz])
    prism = trimesh.convex.convex_hull(pts)
    return Case("crease", np.asarray(prism.vertices), np.asarray(prism.faces), case.hypothesis,
                case.joints, case.palm2obj)


#: A drive-reachable posture (spread, F1 prox/dist, F2 prox/dist, F3 prox/dist; rad) whose three
#: distal links touch a 47.4 mm sphere clear of every other link, with Q > 0. Found by random
#: search (see docs/realize.md: the *flat* pad faces of this hand cannot hold a sphere clear of
#: the palm — the pads are parallel only at a 185 mm gap — so the distal links touch it near
#: their tips).
SPHERE_JOINTS = np.array([1.045, 1.179, 0.457, 1.045, 1.123, 0.608, 1.203, 0.485])
SPHERE_RADIUS = 0.0474


def sphere_case(hand, *, subdivisions: int = 4, joint_error: float = 0.0,
                rng: np.random.Generator | None = None) -> Case:
    """A sphere of :data:`SPHERE_RADIUS` held by the three distal links at :data:`SPHERE_JOINTS`.

    The sphere centre solves ``signed_distance(c, distal_i) = R`` for the three distal links;
    the synthesized contacts are the touch points ``c - R grad sd_i(c)`` (object frame = sphere
    centre at the origin). The hypothesis carries them as sampled finger contact points too
    (``local_points`` / ``local_normals``, distal-link frames), as a ``pad_and_tip`` reach sample
    would; ``contact_point: touch`` ignores them.
    """
    from scipy.optimize import least_squares

    rng = rng or np.random.default_rng(0)
    q = SPHERE_JOINTS.copy()
    frames = hand.fk(q[None]).link_frames[0]
    pads = list(hand.pad_links)
    radius = SPHERE_RADIUS

    def sd(c):
        return hand.signed_distance(np.atleast_2d(c), frames)[pads, 0]

    sol = least_squares(lambda c: sd(c) - radius, hand.fk(q[None]).pad_centres[0].mean(0),
                        xtol=1e-12, ftol=1e-12)
    centre = sol.x
    h = 1e-6
    grad = np.stack([(sd(centre + h * e) - sd(centre - h * e)) / (2 * h) for e in np.eye(3)], 1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    contacts = -radius * grad  # sphere centred on the object origin
    normals = -grad
    sphere = trimesh.creation.icosphere(subdivisions, radius)
    palm2obj = np.eye(4)
    palm2obj[:3, 3] = -centre
    q_h = q.copy()
    if joint_error > 0:
        noise = rng.uniform(-joint_error, joint_error, size=q.shape)
        noise[list(hand.spread_joints)] = noise[hand.spread_joints[0]]
        q_h = hand.clip(q + noise)
    # The touch points as a reach sample's finger contact points (distal-link frames): near the
    # tips, far from the pad centres.
    pad_frames = frames[pads]
    touch_palm = contacts + centre
    local_p = np.einsum("kji,kj->ki", pad_frames[:, :3, :3], touch_palm - pad_frames[:, :3, 3])
    local_n = np.einsum("kji,kj->ki", pad_frames[:, :3, :3], grad)
    hyp = Hypothesis(contacts, normals, palm2obj, q_h, local_points=local_p, local_normals=local_n)
    return Case("sphere", np.asarray(sphere.vertices), np.asarray(sphere.faces), hyp, q, palm2obj)


def intersecting_case(hand) -> Case:
    """A box case whose palm is pushed into the object: the aligned hand intersects it."""
    case = box_case(hand)
    h = case.hypothesis
    palm = h.palm2obj.copy()
    # move the palm along its +z (towards the object) until it is inside the box
    palm[:3, 3] += palm[:3, 2] * 0.09
    hyp = Hypothesis(h.contacts, h.contact_normals, palm, h.joints)
    return Case("intersecting box", case.vertices, case.faces, hyp, case.joints, palm)


def random_hypotheses(hand, vertices: np.ndarray, faces: np.ndarray, n: int,
                      rng: np.random.Generator) -> list[Hypothesis]:
    """``n`` crude hypotheses on a mesh, for timing: a random coupled posture, turned randomly
    and centred on the object, its pad centres projected onto the surface (contacts, outward
    normals) and the palm aligned to them as the planner aligns it. Many collide: realistic
    work for every step of the realization, not a planner's success rate."""
    import open3d as o3d

    from fgs.geometry.transforms import random_rotation
    from fgs.realize.surface import SurfaceNormals, mass_properties

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(faces, np.uint32)))
    normals_of = SurfaceNormals(vertices, faces)
    centre, _ = mass_properties(vertices, faces)
    out = []
    for i in range(n):
        q = _coupled(hand, rng.uniform(0, np.pi), rng.uniform(0.4, 1.4))
        pc, pn = _pads(hand, q)
        rot = random_rotation(rng)
        placed = (pc - pc.mean(0)) @ rot.T + centre
        hit = scene.compute_closest_points(o3d.core.Tensor(placed.astype(np.float32)))
        contacts = hit["points"].numpy().astype(float)
        normals = normals_of(contacts)
        palm2obj = fit_rigid(pc, contacts, pn, -normals)
        out.append(Hypothesis(contacts, normals, palm2obj, q, round=i))
    return out
