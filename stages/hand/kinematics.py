"""Forward kinematics of a hand, vectorised over K configurations (pure numpy).

Every link frame follows the URDF convention (the frame of the joint that carries it), so these
frames equal pybullet's ``getLinkState(...)[4:6]`` on the URDF written by :mod:`fgs.hand.urdf`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from fgs.hand.model import HandModel


@dataclass(frozen=True)
class HandPose:
    """The hand in K configurations, everything in the palm frame.

    link_frames : (K, n_links, 4, 4) float64, link2palm (link order ``hand.link_names``)
    pad_centres : (K, 3, 3) float64, m, pad centre of F1, F2, F3
    pad_normals : (K, 3, 3) float64, unit, out of the pad face (towards a grasped object)
    """

    link_frames: np.ndarray
    pad_centres: np.ndarray
    pad_normals: np.ndarray


def _rot_z_batch(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotations (K, 3, 3) about the unit ``axis (3,)`` by ``q (K,)`` rad (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    kk = k @ k
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * kk


def link_frames(hand: HandModel, joints: np.ndarray) -> np.ndarray:
    """``(K, n_links, 4, 4)`` link2palm for ``joints (K, 8)`` rad (``(8,)`` gives K = 1)."""
    q = np.atleast_2d(np.asarray(joints, dtype=float))
    if q.ndim != 2 or q.shape[1] != len(hand.joints):
        raise ValueError(f"joints must have shape (K, {len(hand.joints)}), got {q.shape}")
    k = q.shape[0]
    frames = np.empty((k, hand.n_links, 4, 4))
    frames[:, 0] = np.eye(4)
    # Joints are stored parents-first (model.parse_hand), so one pass suffices.
    for ji, joint in sorted(enumerate(hand.joints), key=lambda t: t[1].child):
        local = np.broadcast_to(joint.origin, (k, 4, 4)).copy()
        local[:, :3, :3] = joint.origin[:3, :3] @ _rot_z_batch(joint.axis, q[:, ji])
        frames[:, joint.child] = frames[:, joint.parent] @ local
    return frames


def pads_from_frames(hand: HandModel, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pad_centres (K,3,3), pad_normals (K,3,3))`` from ``frames (K, n_links, 4, 4)``."""
    pad = hand.pad
    face = frames[:, list(hand.pad_links)] @ pad.face2link  # (K, 3, 4, 4) face2palm
    centre_face = np.array([pad.centre_u, pad.offset, 0.0])
    centres = face[..., :3, :3] @ centre_face + face[..., :3, 3]
    normals = face[..., :3, 1]
    return centres, normals


def fk(hand: HandModel, joints: np.ndarray) -> HandPose:
    """Forward kinematics: ``joints (K, 8)`` rad in ``JOINT_NAMES`` order -> :class:`HandPose`."""
    frames = link_frames(hand, joints)
    centres, normals = pads_from_frames(hand, frames)
    return HandPose(frames, centres, normals)


def fk_reference(hand: HandModel, joints: np.ndarray) -> list[np.ndarray]:
    """Scalar reference of :func:`link_frames` for ONE configuration ``(8,)``: list of 4x4.

    Composes the URDF chain literally (origin, then the joint rotation) with
    :func:`fgs.geometry.transforms.rot_axis_angle`; used to cross-check the batched kernel.
    """
    from fgs.geometry.transforms import make_transform, rot_axis_angle

    q = np.asarray(joints, dtype=float)
    out: list[np.ndarray | None] = [None] * hand.n_links
    out[0] = np.eye(4)
    remaining = list(enumerate(hand.joints))
    while remaining:
        for item in list(remaining):
            ji, j = item
            if out[j.parent] is None:
                continue
            rot = make_transform(rot_axis_angle(j.axis, np.asarray(q[ji])), np.zeros(3))
            out[j.child] = out[j.parent] @ j.origin @ rot
            remaining.remove(item)
    return [np.asarray(f) for f in out]
