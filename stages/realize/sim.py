"""The pybullet boundary: the only module of fgs that imports pybullet.

A :class:`Simulator` owns one DIRECT (headless) physics client holding two bodies: the hand,
loaded from a URDF with a fixed base, and the object, a static (mass 0) concave triangle mesh
placed at the world origin, so **world frame = object frame**. The hand is posed kinematically
(base pose + joint states are reset, nothing is stepped) and queried with
``getClosestPoints``, which gives signed distances (negative = penetration) per hand link.

Conventions at the boundary:
- poses enter as 4x4 ``palm2obj`` (palm = the URDF frame of the hand's root link); pybullet's
  base pose is the root link's *inertial* frame, so the inertial offset is composed in here;
- quaternions are converted with :func:`fgs.geometry.transforms.quat_wxyz_to_xyzw`;
- joint vectors are ``(8,)`` float64 rad in the order of the hand's ``JOINT_NAMES``; links are
  addressed by their URDF names.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgs.errors import InputError
from fgs.geometry.transforms import (
    invert,
    make_transform,
    matrix_to_quat,
    quat_to_matrix,
    quat_wxyz_to_xyzw,
    quat_xyzw_to_wxyz,
)

log = logging.getLogger(__name__)

#: Index of the root link in pybullet's link numbering.
BASE_LINK = -1
#: radius of the sphere probing the surface near a point (m)
PROBE_RADIUS = 1e-4


def _import_pybullet():
    """pybullet, imported with its C-level "pybullet build time" banner kept off stderr.

    The banner is printed by C code on the first import; stderr belongs to the CLI's messages
    and progress bars, so file descriptor 2 points at /dev/null for the duration of the import.
    """
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    import os

    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import ctypes

            import pybullet

            # Flush C's stdio buffers while fd 2 still points at /dev/null.
            ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


@dataclass(frozen=True)
class LinkDistances:
    """Closest points between every hand link and the object (object frame).

    distance : (n_links,) float64, m, signed (negative = penetration); ``inf`` when the link
               is farther than the query's threshold
    on_object : (n_links, 3) float64, m — the closest point on the object (NaN when inf)
    on_link   : (n_links, 3) float64, m — the closest point on the link (NaN when inf)
    normal    : (n_links, 3) float64 — pybullet's contact normal on the object, towards the link
    """

    distance: np.ndarray
    on_object: np.ndarray
    on_link: np.ndarray
    normal: np.ndarray


def _pose_to_pb(a2b: np.ndarray) -> tuple[list[float], list[float]]:
    q = quat_wxyz_to_xyzw(matrix_to_quat(a2b[:3, :3]))
    return a2b[:3, 3].tolist(), q.tolist()


def _pb_to_pose(pos: Sequence[float], orn: Sequence[float]) -> np.ndarray:
    r = quat_to_matrix(quat_xyzw_to_wxyz(np.asarray(orn, dtype=float)))
    return make_transform(r, np.asarray(pos, dtype=float))


class Simulator:
    """A headless pybullet world with one hand and one static object mesh.

    urdf : the hand's URDF file
    joint_names : (8,) joint names, the order of every joint vector
    vertices : (v, 3) float64, m, object frame; faces : (f, 3) int
    """

    def __init__(
        self,
        urdf: str | Path,
        joint_names: Sequence[str],
        vertices: np.ndarray,
        faces: np.ndarray,
    ) -> None:
        pb = _import_pybullet()
        self._pb = pb
        self._probe: int | None = None
        urdf = Path(urdf)
        if not urdf.is_file():
            raise InputError(f"hand URDF {urdf} does not exist (expected a file from `fgs hand urdf`)")
        vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(faces) == 0:
            raise InputError("realization needs the object as a triangle mesh (vertices (v,3), faces (f,3))")
        self.client = pb.connect(pb.DIRECT)
        try:
            # Without URDF_USE_IMPLICIT_CYLINDER pybullet turns URDF cylinders into tessellated
            # convex hulls with a 1 mm margin: the tip rounds would sit ~1 mm proud of the model.
            self.hand = pb.loadURDF(str(urdf), useFixedBase=True,
                                    flags=pb.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=self.client)
            col = pb.createCollisionShape(
                pb.GEOM_MESH,
                vertices=vertices.tolist(),
                indices=faces.ravel().astype(int).tolist(),
                flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=self.client,
            )
            self.object = pb.createMultiBody(
                baseMass=0, baseCollisionShapeIndex=col, physicsClientId=self.client
            )
            # The triangle mesh's default 1 mm collision margin would bias every distance to a
            # convex link by -1 mm; kinematic queries want the true surface.
            pb.changeDynamics(self.object, BASE_LINK, collisionMargin=0.0, physicsClientId=self.client)
            self._index_links(joint_names)
        except BaseException:
            pb.disconnect(self.client)
            raise

    def _index_links(self, joint_names: Sequence[str]) -> None:
        pb, c = self._pb, self.client
        by_joint: dict[str, int] = {}
        self.link_names: list[str] = [pb.getBodyInfo(self.hand, physicsClientId=c)[0].decode()]
        self._link_ids: list[int] = [BASE_LINK]
        for j in range(pb.getNumJoints(self.hand, physicsClientId=c)):
            info = pb.getJointInfo(self.hand, j, physicsClientId=c)
            by_joint[info[1].decode()] = j
            self.link_names.append(info[12].decode())
            self._link_ids.append(j)
        missing = [n for n in joint_names if n not in by_joint]
        if missing:
            raise InputError(f"hand URDF lacks joint(s) {', '.join(missing)} named by the hand model")
        self.joint_ids = [by_joint[n] for n in joint_names]
        self._row = {lid: i for i, lid in enumerate(self._link_ids)}
        # pybullet's base pose is the root link's inertial frame: keep palm <-> inertial.
        dyn = pb.getDynamicsInfo(self.hand, BASE_LINK, physicsClientId=c)
        self._inertial2palm = _pb_to_pose(dyn[3], dyn[4])
        self._palm2inertial = invert(self._inertial2palm)
        #: (n_links, 4, 4) link frames of the current state, computed on first use
        self._frames: np.ndarray | None = None

    # --- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        if self.client is not None and self.client >= 0:
            with contextlib.suppress(Exception):
                self._pb.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- state ------------------------------------------------------------------------------
    def link_index(self, name: str) -> int:
        """Row of link ``name`` in the per-link arrays (0 = the root link)."""
        try:
            return self.link_names.index(name)
        except ValueError:
            raise InputError(f"hand URDF has no link named {name!r}") from None

    def set_state(self, palm2obj: np.ndarray, joints: np.ndarray) -> None:
        """Pose the hand: palm frame ``palm2obj`` (4,4), joints (8,) rad."""
        pb, c = self._pb, self.client
        pos, orn = _pose_to_pb(np.asarray(palm2obj, dtype=float) @ self._inertial2palm)
        pb.resetBasePositionAndOrientation(self.hand, pos, orn, physicsClientId=c)
        for jid, q in zip(self.joint_ids, np.asarray(joints, dtype=float), strict=True):
            pb.resetJointState(self.hand, jid, float(q), physicsClientId=c)
        self._frames = None

    def link_frames(self, rows: Sequence[int] | None = None) -> np.ndarray:
        """(n, 4, 4) link2obj of the URDF frames of links ``rows`` (default all) now."""
        if self._frames is None:
            self._frames = self._all_frames()
        if rows is None:
            return self._frames.copy()
        return self._frames[np.asarray(rows, dtype=int)]

    def _all_frames(self) -> np.ndarray:
        # Every link's frame in one pybullet call and one batched conversion (the descent asks
        # for the pads' frames several times per state; the frames hold until set_state).
        pb, c = self._pb, self.client
        links = self._link_ids[1:]
        states = pb.getLinkStates(self.hand, links, computeForwardKinematics=True,
                                  physicsClientId=c)
        pos0, orn0 = pb.getBasePositionAndOrientation(self.hand, physicsClientId=c)
        pos = np.array([pos0] + [st[4] for st in states], dtype=float)
        orn = np.array([orn0] + [st[5] for st in states], dtype=float)
        out = make_transform(quat_to_matrix(quat_xyzw_to_wxyz(orn)), pos)
        out[0] = out[0] @ self._palm2inertial
        return out

    def surface_points(self, points: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
        """Closest object points to ``points (n,3)`` (object frame) within ``threshold`` m.

        Returns ``(distance (n,) m, unsigned (also positive inside the mesh); inf when farther
        than threshold, closest (n,3) m (NaN when inf))``.
        A tiny sphere probe is queried against the mesh's bounding-volume tree.
        """
        pb, c = self._pb, self.client
        if self._probe is None:
            self._probe = pb.createCollisionShape(pb.GEOM_SPHERE, radius=PROBE_RADIUS,
                                                  physicsClientId=c)
        pts = np.asarray(points, dtype=float)
        dist = np.full(len(pts), np.inf)
        closest = np.full((len(pts), 3), np.nan)
        for i, p in enumerate(pts):
            for r in pb.getClosestPoints(bodyA=self.object, bodyB=-1, distance=float(threshold),
                                         collisionShapeB=self._probe,
                                         collisionShapePositionB=p.tolist(), physicsClientId=c):
                if r[8] < dist[i]:
                    dist[i] = r[8]
                    closest[i] = r[5]
        return dist + PROBE_RADIUS, closest

    def distances(self, threshold: float, links: Sequence[int] | None = None) -> LinkDistances:
        """Signed closest distances of hand links to the object within ``threshold`` (m).

        ``links``: rows (see :meth:`link_index`) to query; default every link. A mesh gives one
        closest point per nearby triangle; the minimum per link is kept.
        """
        pb, c = self._pb, self.client
        n = len(self._link_ids)
        dist = np.full(n, np.inf)
        on_obj = np.full((n, 3), np.nan)
        on_link = np.full((n, 3), np.nan)
        normal = np.full((n, 3), np.nan)
        if links is None:
            results = pb.getClosestPoints(self.hand, self.object, float(threshold),
                                          physicsClientId=c)
        else:
            results = []
            for row in links:
                results.extend(pb.getClosestPoints(
                    self.hand, self.object, float(threshold),
                    linkIndexA=self._link_ids[row], physicsClientId=c))
        for r in results:
            row = self._row[r[3]]
            if r[8] < dist[row]:
                dist[row] = r[8]
                on_link[row] = r[5]
                on_obj[row] = r[6]
                normal[row] = r[7]
        return LinkDistances(dist, on_obj, on_link, normal)


@contextlib.contextmanager
def simulator(
    urdf: str | Path, joint_names: Sequence[str], vertices: np.ndarray, faces: np.ndarray
) -> Iterator[Simulator]:
    """A :class:`Simulator` that is disconnected on exit."""
    sim = Simulator(urdf, joint_names, vertices, faces)
    try:
        yield sim
    finally:
        sim.close()
