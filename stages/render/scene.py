"""Pictures of a grasp with pybullet's CPU renderer (TinyRenderer): the second pybullet
boundary after :mod:`fgs.realize.sim` (headless; no display, no GPU).

:func:`render_grasp` builds a DIRECT client with the hand's URDF (its visuals are the collision
primitives of the hand model, :mod:`fgs.hand.urdf`), the object mesh as a visual shape at the
origin (world frame = object frame) and small spheres at the marked points, poses the hand
(``palm2obj`` (4,4), joints (8,) rad in ``JOINT_NAMES`` order) and renders through a
:class:`fgs.render.camera.Camera`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgs.geometry.transforms import matrix_to_quat, quat_wxyz_to_xyzw
from fgs.realize.sim import _import_pybullet
from fgs.render.camera import Camera

OBJECT_RGBA = (0.55, 0.72, 0.9, 1.0)


@dataclass(frozen=True)
class Picture:
    """rgb (H,W,3) uint8; depth (H,W) float depth-buffer values in [0,1];
    body (H,W) int: 0 background, 1 object, 2 hand; link (H,W) int: the hand's
    link row (0 = palm, URDF order) where body == 2, else -1."""

    rgb: np.ndarray
    depth: np.ndarray
    body: np.ndarray
    link: np.ndarray


def _pose(t: np.ndarray) -> tuple[list[float], list[float]]:
    return (np.asarray(t, float)[:3, 3].tolist(),
            quat_wxyz_to_xyzw(matrix_to_quat(np.asarray(t, float)[:3, :3])).tolist())


def render_grasp(urdf: str | Path, joint_names: Sequence[str], vertices: np.ndarray,
                 faces: np.ndarray, palm2obj: np.ndarray, joints: np.ndarray,
                 camera: Camera) -> Picture:
    """Render the object and the posed hand (contacts are drawn on the picture afterwards,
    :func:`fgs.render.core.mark`, so the pads cannot hide them)."""
    pb = _import_pybullet()
    c = pb.connect(pb.DIRECT)
    try:
        hand = pb.loadURDF(str(urdf), useFixedBase=True, flags=pb.URDF_USE_IMPLICIT_CYLINDER,
                           physicsClientId=c)
        v = np.asarray(vertices, float)
        f = np.asarray(faces, np.int64)
        # both windings: TinyRenderer culls back faces, and scanned meshes are not consistently
        # oriented (the bunny would show holes)
        f = np.concatenate([f, f[:, ::-1]])
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=v.tolist(), indices=f.ravel().tolist(),
                                   rgbaColor=list(OBJECT_RGBA), physicsClientId=c)
        obj = pb.createMultiBody(0, -1, vis, physicsClientId=c)
        # the palm pose is the URDF root frame; pybullet's base pose is its inertial frame
        ipos, iorn = pb.getDynamicsInfo(hand, -1, physicsClientId=c)[3:5]
        pos, orn = pb.multiplyTransforms(*_pose(palm2obj), ipos, iorn)
        pb.resetBasePositionAndOrientation(hand, pos, orn, physicsClientId=c)
        by_name = {pb.getJointInfo(hand, j, physicsClientId=c)[1].decode(): j
                   for j in range(pb.getNumJoints(hand, physicsClientId=c))}
        for name, q in zip(joint_names, np.asarray(joints, float), strict=True):
            pb.resetJointState(hand, by_name[name], float(q), physicsClientId=c)
        w, h, rgba, depth, seg = pb.getCameraImage(
            camera.width, camera.height, camera.view.T.ravel().tolist(),
            camera.proj.T.ravel().tolist(), renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, lightDirection=[0.3, -0.4, 1.0],
            shadow=0, physicsClientId=c)
    finally:
        pb.disconnect(c)
    rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3]
    seg = np.asarray(seg, np.int64).reshape(h, w)
    uid = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    link = np.where(seg >= 0, (seg >> 24) - 1, -2)
    body = np.zeros((h, w), np.int64)
    body[uid == obj] = 1
    body[uid == hand] = 2
    # pybullet's link index -1 is the root (palm): row 0 of the URDF's link order
    return Picture(rgb, np.asarray(depth, float).reshape(h, w), body,
                   np.where(body == 2, link + 1, -1))
