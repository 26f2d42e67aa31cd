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


def _rot_batch(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotations (K, 3, 3) about the unit ``axis (3,)`` by ``q (K,)`` rad (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def chain(hand: HandModel, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rots (n_links, K, 3, 3), trans (n_links, K, 3))``: link2palm rotations and
    translations for ``joints (K, 8)`` rad. The contiguous per-link layout is what the sampler
    uses; :func:`link_frames` assembles the 4x4 frames."""
    q = np.atleast_2d(np.asarray(joints, dtype=float))
    if q.ndim != 2 or q.shape[1] != len(hand.joints):
        raise ValueError(f"joints must have shape (K, {len(hand.joints)}), got {q.shape}")
    k = q.shape[0]
    rots = np.empty((hand.n_links, k, 3, 3))
    trans = np.empty((hand.n_links, k, 3))
    rots[0] = np.eye(3)
    trans[0] = 0.0
    # Joints are stored parents-first (model.parse_hand), so one pass in child order suffices.
    for ji, joint in sorted(enumerate(hand.joints), key=lambda t: t[1].child):
        rp, tp = rots[joint.parent], trans[joint.parent]
        r0 = (rp.reshape(-1, 3) @ joint.origin[:3, :3]).reshape(k, 3, 3)
        trans[joint.child] = tp + rp @ joint.origin[:3, 3]
        ax = joint.axis
        if abs(abs(ax[2]) - 1.0) < 1e-12:
            # Rotation about +-z mixes only the first two columns: elementwise, no matmul.
            ang = q[:, ji] * np.sign(ax[2])
            c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
            out = rots[joint.child]
            out[:, :, 0] = c * r0[:, :, 0] + s * r0[:, :, 1]
            out[:, :, 1] = c * r0[:, :, 1] - s * r0[:, :, 0]
            out[:, :, 2] = r0[:, :, 2]
        else:
            rots[joint.child] = r0 @ _rot_batch(ax, q[:, ji])
    return rots, trans


def link_frames(hand: HandModel, joints: np.ndarray) -> np.ndarray:
    """``(K, n_links, 4, 4)`` link2palm for ``joints (K, 8)`` rad (``(8,)`` gives K = 1)."""
    return assemble(*chain(hand, joints))


def assemble(rots: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """4x4 frames ``(K, n_links, 4, 4)`` from :func:`chain`'s per-link arrays."""
    n_links, k = trans.shape[:2]
    frames = np.zeros((k, n_links, 4, 4))
    frames[..., :3, :3] = rots.transpose(1, 0, 2, 3)
    frames[..., :3, 3] = trans.transpose(1, 0, 2)
    frames[..., 3, 3] = 1.0
    return frames


def pads_from_chain(hand: HandModel, rots: np.ndarray,
                    trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pad_centres (K,3,3), pad_normals (K,3,3))`` from :func:`chain`'s arrays."""
    pad = hand.pad
    r_face = pad.face2link[:3, :3]
    centre_link = r_face @ np.array([pad.centre_u, pad.offset, 0.0])
    normal_link = r_face[:, 1]
    idx = list(hand.pad_links)
    r = rots[idx]  # (3, K, 3, 3)
    centres = np.einsum("fkij,j->kfi", r, centre_link) + trans[idx].transpose(1, 0, 2)
    normals = np.einsum("fkij,j->kfi", r, normal_link)
    return centres, normals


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
    rots, trans = chain(hand, joints)
    centres, normals = pads_from_chain(hand, rots, trans)
    return HandPose(assemble(rots, trans), centres, normals)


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
