"""The dynamic hold test in pybullet (the simulator layer, beside :mod:`fgs.realize.sim`).

A :class:`HoldWorld` owns one DIRECT client with the hand (URDF, fixed base) and the object as a
**dynamic** body: mass ``cfg.mass`` kg with its centre of mass at the planner's centroid, and a
collision shape that is a convex decomposition of the mesh (:func:`convex_parts`, pybullet's
V-HACD, cached per mesh sha256). Friction: the object's lateral coefficient is μ and every hand
link's is 1, so pybullet's combined coefficient (their product) is μ.

:meth:`HoldWorld.test` poses the hand at a realized grasp (palm2obj (4,4), joints (8,) rad in
``JOINT_NAMES`` order), lets the finger motors squeeze without gravity — every flexion joint's
position target lies ``squeeze_deg`` beyond its realized angle, its torque bounded by
``cfg.torque`` N m; the spread joints hold their angle; with ``cfg.worm`` every flexion joint
is non-backdrivable, a ratchet on its open limit (:meth:`HoldWorld._ratchet`) — and saves that
state with the fingers that touch the object. Then, for each
of the six directions in turn, it restores the saved state (a fresh start), turns gravity on
along the direction for ``duration_s`` and measures how far the object moved and turned
(:mod:`fgs.realize.hold`). Object frame = world frame at the start.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from fgs.artifacts.core import write_atomic
from fgs.realize.hold import DIRECTION_VECTORS, HoldConfig, HoldResult, pose_change, within
from fgs.realize.sim import BASE_LINK, _import_pybullet, _pb_to_pose, _pose_to_pb

log = logging.getLogger(__name__)

#: rad; the ratchet's lower limit stays this far below a joint's upper limit (see _ratchet)
_LIMIT_GAP = 1e-3

#: V-HACD parameters (pybullet.vhacd); measured on the catalogue in docs/hold.md
VHACD = {"resolution": 1000000, "depth": 20, "concavity": 0.001, "maxNumVerticesPerCH": 128}


def mesh_sha256(vertices: np.ndarray, faces: np.ndarray) -> str:
    """sha256 of the mesh geometry (float64 vertices, int64 faces): the decomposition's cache key."""
    h = hashlib.sha256(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """File descriptors 1 and 2 to /dev/null: V-HACD prints its progress from C."""
    import ctypes
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
            ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def convex_parts(vertices: np.ndarray, faces: np.ndarray, cache_dir: str | Path,
                 resolution: int = VHACD["resolution"]) -> Path:
    """An OBJ file of convex hulls approximating the mesh (V-HACD with ``resolution`` voxels),
    cached as ``cache_dir/<mesh sha256>.obj`` (``<sha256>-<resolution>.obj`` off the default)."""
    import trimesh

    cache_dir = Path(cache_dir)
    tag = "" if resolution == VHACD["resolution"] else f"-{resolution}"
    out = cache_dir / f"{mesh_sha256(vertices, faces)}{tag}.obj"
    if out.is_file():
        return out
    cache_dir.mkdir(parents=True, exist_ok=True)
    pb = _import_pybullet()
    with tempfile.TemporaryDirectory(prefix="fgs-vhacd-") as tmp:
        src = Path(tmp) / "in.obj"
        trimesh.Trimesh(vertices, faces, process=False).export(src)
        dst = Path(tmp) / "out.obj"
        with _quiet():
            pb.vhacd(str(src), str(dst), str(Path(tmp) / "log.txt"),
                     **{**VHACD, "resolution": int(resolution)})
        if not dst.is_file() or dst.stat().st_size == 0:
            raise RuntimeError("V-HACD wrote no decomposition")
        # the temporary directory may sit on another filesystem: copied next to the cache under
        # a name of its own (two Dask workers may decompose the same mesh at once), then renamed
        write_atomic(out, lambda tmp: shutil.copyfile(dst, tmp))
    log.info("convex decomposition of the mesh cached at %s", out)
    return out


class HoldWorld:
    """The hand (fixed base) and the object (dynamic, convex parts) for hold tests.

    urdf : the hand's URDF; joint_names : the order of joint vectors; parts : OBJ of convex
    hulls (:func:`convex_parts`); centroid (3,) m: the object's centre of mass, object frame;
    flexion : indices (into joint_names) of the joints that squeeze; cfg, friction μ.
    """

    def __init__(self, urdf: str | Path, joint_names: Sequence[str], parts: str | Path,
                 centroid: np.ndarray, flexion: Sequence[int], cfg: HoldConfig,
                 friction: float, fingers: Sequence[Sequence[int]] = ()) -> None:
        pb = _import_pybullet()
        self._pb, self.cfg = pb, cfg
        self.c = c = pb.connect(pb.DIRECT)
        try:
            pb.setTimeStep(cfg.time_step, physicsClientId=c)
            # with the default 50 iterations a grasp's outcome changed with the iteration count
            # and the time step; from 500 on it does not (docs/hold.md)
            pb.setPhysicsEngineParameter(numSolverIterations=int(cfg.solver_iterations),
                                         physicsClientId=c)
            self.hand = pb.loadURDF(str(urdf), useFixedBase=True,
                                    flags=pb.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=c)
            col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(parts), physicsClientId=c)
            self.com = np.asarray(centroid, float)
            self.obj = pb.createMultiBody(cfg.mass, col, -1, [0, 0, 0], [0, 0, 0, 1],
                                          baseInertialFramePosition=self.com.tolist(),
                                          physicsClientId=c)
            # no collision margin: Bullet's default 1 mm would inflate every hull by 1 mm
            # Bullet combines a pair's spinning friction as s_a f_b + s_b f_a (not the product
            # lateral friction uses): with the hand's f = 1 and s = 0 the pair's torsional
            # coefficient is the object's s. Both bodies are multibodies, whose contacts get the
            # torsional row whenever s > 0; the rigid-body solver would also want the pair's
            # rolling friction > 0, hence the negligible 1 µm.
            spin = float(cfg.spinning)
            pb.changeDynamics(self.obj, BASE_LINK, lateralFriction=float(friction),
                              spinningFriction=spin, rollingFriction=1e-6 if spin > 0 else 0.0,
                              collisionMargin=0.0,
                              physicsClientId=c)
            by_name = {}
            for j in range(pb.getNumJoints(self.hand, physicsClientId=c)):
                by_name[pb.getJointInfo(self.hand, j, physicsClientId=c)[1].decode()] = j
                pb.changeDynamics(self.hand, j, lateralFriction=1.0, spinningFriction=0.0,
                                  rollingFriction=0.0, physicsClientId=c)
            pb.changeDynamics(self.hand, BASE_LINK, lateralFriction=1.0, spinningFriction=0.0,
                              rollingFriction=0.0, physicsClientId=c)
            self.joint_ids = [by_name[n] for n in joint_names]
            self.flexion = set(int(i) for i in flexion)
            self._flex_ids = [self.joint_ids[i] for i in sorted(self.flexion)]
            # pybullet's link j is the child of joint j: a finger's links are its joints'
            self._finger_of = {self.joint_ids[j]: f for f, js in enumerate(fingers) for j in js}
            self._lower: dict[int, float] = {}
            self._upper: dict[int, float] = {}
            dyn = pb.getDynamicsInfo(self.hand, BASE_LINK, physicsClientId=c)
            self._inertial2palm = _pb_to_pose(dyn[3], dyn[4])
        except BaseException:
            pb.disconnect(c)
            raise

    def close(self) -> None:
        if self.c >= 0:
            with contextlib.suppress(Exception):
                self._pb.disconnect(self.c)
            self.c = -1

    def __enter__(self) -> HoldWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _object_pose(self) -> np.ndarray:
        pos, orn = self._pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.c)
        return _pb_to_pose(pos, orn)

    def _steps(self, seconds: float) -> None:
        pb, c = self._pb, self.c
        for _ in range(max(1, round(seconds / self.cfg.time_step))):
            pb.stepSimulation(physicsClientId=c)
            if self.cfg.worm:
                self._ratchet()

    def _ratchet(self) -> None:
        """The worm gear: a flexion joint's lower (open) limit follows the most closed angle
        it has reached, so the motor closes it but no load on the finger opens it again."""
        pb, c = self._pb, self.c
        ids = self._flex_ids
        for jid, (q, *_) in zip(ids, pb.getJointStates(self.hand, ids, physicsClientId=c),
                                strict=True):
            # Bullet drops a joint limit whose bounds coincide: keep the lower one just below
            q = min(q, self._upper[jid] - _LIMIT_GAP)
            if q > self._lower[jid]:
                self._set_lower(jid, q)

    def _set_lower(self, jid: int, lower: float) -> None:
        """Set flexion joint ``jid``'s lower (open) limit; its upper one stays."""
        self._lower[jid] = lower
        self._pb.changeDynamics(self.hand, jid, jointLowerLimit=lower,
                                jointUpperLimit=self._upper[jid], physicsClientId=self.c)

    def test(self, palm2obj: np.ndarray, joints: np.ndarray, run: int = -1) -> HoldResult:
        """Squeeze, then gravity along each of the six directions from that state."""
        pb, c, cfg = self._pb, self.c, self.cfg
        pb.setGravity(0, 0, 0, physicsClientId=c)
        pos, orn = _pose_to_pb(np.asarray(palm2obj, float) @ self._inertial2palm)
        pb.resetBasePositionAndOrientation(self.hand, pos, orn, physicsClientId=c)
        # pybullet's base pose is the inertial frame (centre of mass, axes of the object frame):
        # the object's own frame then sits at the world origin
        pb.resetBasePositionAndOrientation(self.obj, self.com.tolist(), [0, 0, 0, 1],
                                           physicsClientId=c)
        pb.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        squeeze, preopen = np.deg2rad(cfg.squeeze_deg), np.deg2rad(cfg.preopen_deg)
        for k, (jid, q) in enumerate(zip(self.joint_ids, np.asarray(joints, float), strict=True)):
            lo, hi = pb.getJointInfo(self.hand, jid, physicsClientId=c)[8:10]
            if k in self.flexion:
                # the fingers start a little open and close onto the object: a pad that starts
                # inside the (approximate) hull would be pushed out violently
                start, target, force = max(float(q) - preopen, lo), min(float(q) + squeeze, hi), cfg.torque
            else:
                start, target, force = float(q), float(q), 50.0 * cfg.torque
            pb.resetJointState(self.hand, jid, start, 0.0, physicsClientId=c)
            if k in self.flexion:
                start = min(start, hi - _LIMIT_GAP)
                self._upper[jid] = hi
                self._set_lower(jid, start if cfg.worm else lo)  # the ratchet starts here
            pb.setJointMotorControl2(self.hand, jid, pb.POSITION_CONTROL, targetPosition=target,
                                     force=force, physicsClientId=c)
        self._steps(cfg.squeeze_s)
        start = self._object_pose()
        touching = {self._finger_of.get(cp[3]) for cp in
                    pb.getContactPoints(self.hand, self.obj, physicsClientId=c)} - {None}
        state = pb.saveState(physicsClientId=c)
        saved_lower = dict(self._lower)
        held, shift, turn = np.zeros(6, bool), np.zeros(6), np.zeros(6)
        try:
            for d, g in enumerate(DIRECTION_VECTORS * cfg.gravity):
                pb.restoreState(stateId=state, physicsClientId=c)
                if cfg.worm:  # saveState does not keep joint limits: the ratchet's as squeezed
                    for jid, q in saved_lower.items():
                        self._set_lower(jid, q)
                pb.setGravity(*g.tolist(), physicsClientId=c)
                self._steps(cfg.duration_s)
                shift[d], turn[d] = pose_change(start, self._object_pose())
                held[d] = within(cfg, shift[d], turn[d])
        finally:
            pb.removeState(state, physicsClientId=c)
        return HoldResult(run, held, shift, turn, len(touching) if self._finger_of else -1)


def hold_tests(urdf: str | Path, hand, vertices: np.ndarray, faces: np.ndarray,
               centroid: np.ndarray, grasps: Sequence[tuple[int, np.ndarray, np.ndarray]],
               cfg: HoldConfig, friction: float, cache_dir: str | Path,
               control: str = "grasp") -> list[HoldResult]:
    """Hold-test ``grasps`` — ``(run, palm2obj (4,4), joints (8,))`` triples — on the object
    (mesh ``vertices``/``faces`` m, centre of mass ``centroid``), as realized or as one of the
    controls of :func:`fgs.realize.hold.control_pose`."""
    from fgs.realize.hold import control_pose

    flexion = [j for f in hand.fingers for j in (f.proximal, f.distal)]
    fingers = [[j for j in (f.spread, f.proximal, f.distal) if j >= 0] for f in hand.fingers]
    parts = convex_parts(vertices, faces, cache_dir, cfg.vhacd_resolution)
    out = []
    for run, palm, q in grasps:
        p, j = control_pose(control, palm, q, flexion, cfg.control_backoff)
        # a world per grasp: a reused one carries contact caches from the previous test, which
        # made results depend on the order of the grasps
        with HoldWorld(urdf, hand.joint_names, parts, centroid, flexion, cfg, friction,
                       fingers) as world:
            out.append(world.test(p, j, run))
    return out
