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
from fgs.geometry.transforms import fit_rigid
from fgs.realize.core import Hypothesis
from scipy.optimize import minimize_scalar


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


def sphere_case(hand, *, radius: float = 0.03, subdivisions: int = 4) -> Case:
    """A sphere held by the three tip rounds (see docs/realize.md: the flat pads cannot hold a
    sphere clear of the palm)."""
    raise NotImplementedError


def intersecting_case(hand) -> Case:
    """A box case whose palm is pushed into the object: the aligned hand intersects it."""
    case = box_case(hand)
    h = case.hypothesis
    palm = h.palm2obj.copy()
    # move the palm along its +z (towards the object) until it is inside the box
    palm[:3, 3] += palm[:3, 2] * 0.09
    hyp = Hypothesis(h.contacts, h.contact_normals, palm, h.joints)
    return Case("intersecting box", case.vertices, case.faces, hyp, case.joints, palm)
