"""What realization needs to know about a hand: joints, limits, fingers and their links.

:class:`HandSpec` is a small, explicit description built from a :class:`fgs.hand.HandModel`
by :func:`from_hand_model` (or written by hand in tests), so the realization steps do not
depend on the hand model's internals. Joint vectors are ``(8,)`` rad in ``joint_names`` order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class FingerSpec:
    """One finger.

    name : ``F1`` / ``F2`` / ``F3``
    links : URDF link names moved by the finger's flexion joints (proximal, distal, ...)
    pad_link : URDF name of the distal link carrying the pad
    proximal, distal : indices into the joint vector
    """

    name: str
    links: tuple[str, ...]
    pad_link: str
    proximal: int
    distal: int


@dataclass(frozen=True)
class HandSpec:
    """joint_names (8,), lower/upper (8,) rad, fingers (F1, F2, F3), spread joint indices,
    pad_centres / pad_normals (3,3): each pad's centre (m) and outward face normal in its pad
    link's URDF frame; pad_grid (m,3): probe points spread over the pad face (pad link frame,
    the same for every finger) that locate the contact patch; ``coupling`` = distal/proximal
    ratio before breakaway (Barrett: 1/3); pad_across (3,) unit: the face's across axis in the
    pad link's frame, along which its surface is swept straight over ``pad_width`` m, centred
    on the point ``pad_origin`` (3,) m of that frame (None: unknown; :mod:`fgs.realize.extent`)."""

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    fingers: tuple[FingerSpec, ...]
    spread: tuple[int, ...]
    pad_centres: np.ndarray
    pad_normals: np.ndarray
    pad_grid: np.ndarray
    coupling: float = 1.0 / 3.0
    #: forward kinematics ``joints (K, 8) -> link2palm (K, n_links, 4, 4)`` in ``link_names``
    #: order (the descent's Jacobians); None: not available
    fk: Callable[[np.ndarray], np.ndarray] | None = None
    link_names: tuple[str, ...] = ()
    pad_across: np.ndarray | None = None
    pad_width: float = 0.0
    pad_origin: np.ndarray | None = None

    @property
    def pad_links(self) -> tuple[str, ...]:
        return tuple(f.pad_link for f in self.fingers)

    def clip(self, joints: np.ndarray) -> np.ndarray:
        """Joints within limits, spread joints equal (one motor drives both)."""
        q = np.clip(np.asarray(joints, dtype=float), self.lower, self.upper)
        if len(self.spread) > 1:
            q[list(self.spread)] = q[self.spread[0]]
        return q


def from_hand_model(hand: Any) -> HandSpec:
    """A :class:`HandSpec` from a :class:`fgs.hand.HandModel` (same joint order and link names
    as the URDF that :func:`fgs.hand.urdf.write_urdf` writes for it)."""
    names = hand.link_names
    pad = hand.pad
    centre_face = np.array([pad.centre_u, pad.offset, 0.0, 1.0])
    fingers = []
    for f in hand.fingers:
        links = (names[hand.joints[f.proximal].child], names[hand.joints[f.distal].child])
        fingers.append(FingerSpec(f.name.upper(), links, names[f.distal_link], f.proximal, f.distal))
    centre = (pad.face2link @ centre_face)[:3]
    normal = pad.face2link[:3, 1]
    # 5 x 3 probes over the face: every 1/5 of its length, the centre line and +-1/3 width.
    uu, ww = np.meshgrid(pad.centre_u + pad.length * np.linspace(-0.4, 0.4, 5),
                         pad.width * np.array([-1 / 3, 0.0, 1 / 3]), indexing="ij")
    face_pts = np.stack([uu.ravel(), np.full(uu.size, pad.offset), ww.ravel(),
                         np.ones(uu.size)], 1)
    grid = (face_pts @ pad.face2link.T)[:, :3]
    n = len(fingers)
    return HandSpec(
        joint_names=tuple(hand.joint_names),
        lower=np.asarray(hand.lower, dtype=float),
        upper=np.asarray(hand.upper, dtype=float),
        fingers=tuple(fingers),
        spread=tuple(int(j) for j in hand.spread_joints),
        pad_centres=np.tile(centre, (n, 1)),
        pad_normals=np.tile(normal, (n, 1)),
        pad_grid=grid,
        coupling=float(hand.distal_ratio),
        fk=lambda q: hand.fk(q).link_frames,
        link_names=tuple(names),
        pad_across=pad.face2link[:3, 2].copy(),
        pad_width=float(pad.width),
        pad_origin=pad.face2link[:3, 3].copy(),
    )
