"""The dynamic hold test's records and criterion (pure numpy; the simulation is
:mod:`fgs.realize.holdsim`, the only other pybullet module).

A realized grasp **holds** in one direction when, after the fingers squeeze and gravity then acts
along that direction for ``duration`` s, the object is within ``max_shift`` m and
``max_turn`` rad of its pose after the squeeze; it holds overall when it holds in all six
directions ``+x, -x, +y, -y, +z, -z`` (object frame), each tried from a fresh start.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from fgs.configtypes import param
from fgs.geometry.transforms import make_transform

#: the six gravity directions, in order (object frame)
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
DIRECTION_VECTORS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                             float)


@dataclass(frozen=True)
class HoldConfig:
    """The dynamic hold test (the ``hold`` section of pipeline.yaml)."""

    mass: float = param(0.2, "mass of the object, kg", gt=0)
    friction: float = param(
        0.0, "friction coefficient between pads and object (the product of the two bodies' "
        "pybullet coefficients); 0 = the planner's quality.friction", ge=0)
    spinning: float = param(
        0.0, "torsional friction of a pad contact, m: the largest torque about the contact "
        "normal per newton of normal force (pybullet spinningFriction; 0 = point contacts, the "
        "model of Q)", ge=0, le=0.05)
    torque: float = param(1.0, "bound of each finger joint's motor while squeezing, N m", gt=0)
    squeeze_deg: float = param(
        10.0, "each flexion joint's motor target lies this far beyond its realized angle, deg "
        "(the squeeze; the torque bound limits the force)", gt=0, le=90)
    preopen_deg: float = param(
        5.0, "the flexion joints start this far open of their realized angle and close onto "
        "the object, deg (a pad starting inside the approximate hull would be pushed out)", ge=0,
        le=45)
    worm: bool = param(
        True, "the finger joints are non-backdrivable, as the Barrett's worm-gear drives: a "
        "flexion joint never opens past the most closed angle it reached (false: a load can push "
        "a finger open against its bounded motor)")
    gravity: float = param(9.81, "gravity while the object is held, m/s^2", ge=0)
    # squeeze_s, duration_s and time_step bound the physics steps of one grasp test (squeeze +
    # six directions: at most 7 x 1e5)
    squeeze_s: float = param(0.5, "squeeze time without gravity, s", gt=0, le=10)
    duration_s: float = param(1.0, "time gravity acts along each direction, s", gt=0, le=10)
    max_shift: float = param(0.02, "the object holds when it moved at most this far (m) ...", gt=0)
    max_turn_deg: float = param(15.0, "... and turned at most this much (deg) from its pose "
                                "after the squeeze", gt=0)
    control_backoff: float = param(0.03, "the backed-off control: palm this far (m) back "
                                   "along its approach", gt=0)
    time_step: float = param(1.0 / 240.0, "physics time step, s", ge=1e-4, le=0.01)
    solver_iterations: int = param(
        500, "iterations of Bullet's contact solver per step (pybullet's default 50 does not "
        "converge on these grasps: docs/hold.md, 'Solver convergence')", ge=1, le=100_000)
    vhacd_resolution: int = param(
        1000000, "voxels of the V-HACD convex decomposition of the object (pybullet.vhacd; "
        "1e6: hull surface within 0.5 mm of the bunny's contacts, 1e5: 1.7 mm)", ge=10000,
        le=16000000)

    @property
    def max_turn(self) -> float:
        return float(np.deg2rad(self.max_turn_deg))

    def to_dict(self) -> dict:
        return asdict(self)


#: what is tested: the grasp as realized, or one of the two controls that must not hold
CONTROLS = ("grasp", "backoff", "open")


@dataclass(frozen=True)
class HoldResult:
    """One grasp's test: ``run`` index; ``held`` (6,) bool per DIRECTIONS; ``shift`` (6,) m and
    ``turn`` (6,) rad of the object's centre of mass frame from its post-squeeze pose at the
    end; ``fingers`` touching the object (any of their links) after the squeeze."""

    run: int
    held: np.ndarray
    shift: np.ndarray
    turn: np.ndarray
    #: fingers touching the object after the squeeze (-1: not recorded)
    fingers: int = -1

    @property
    def holds(self) -> bool:
        return bool(np.all(self.held))

    def to_dict(self) -> dict:
        return {"held": self.holds, "fingers": int(self.fingers),
                "directions": {d: bool(h) for d, h in zip(DIRECTIONS, self.held, strict=True)},
                "shift_m": {d: float(s) for d, s in zip(DIRECTIONS, self.shift, strict=True)},
                "turn_rad": {d: float(t) for d, t in zip(DIRECTIONS, self.turn, strict=True)}}


def pose_change(start: np.ndarray, end: np.ndarray) -> tuple[float, float]:
    """``(shift m, turn rad)`` between two 4x4 object poses (shift of the frame origin)."""
    shift = float(np.linalg.norm(end[:3, 3] - start[:3, 3]))
    r = start[:3, :3].T @ end[:3, :3]
    turn = float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    return shift, turn


def within(cfg: HoldConfig, shift: float, turn: float) -> bool:
    """The hold criterion: moved at most ``max_shift`` and turned at most ``max_turn``."""
    return shift <= cfg.max_shift and turn <= cfg.max_turn


def hold_rates(results: list[HoldResult]) -> dict[str, float]:
    """``hold`` (all six) and one rate per direction, over ``results`` (NaN when empty)."""
    if not results:
        return {"hold": float("nan"), **{d: float("nan") for d in DIRECTIONS}}
    held = np.array([r.held for r in results], bool)
    return {"hold": float(held.all(1).mean()),
            **{d: float(held[:, k].mean()) for k, d in enumerate(DIRECTIONS)}}


def control_pose(control: str, palm2obj: np.ndarray, joints: np.ndarray, flexion: Sequence[int],
                 backoff: float) -> tuple[np.ndarray, np.ndarray]:
    """The pose a control tests: ``grasp`` as realized, ``backoff`` (palm ``backoff`` m back
    along -z, its approach), ``open`` (every flexion joint at 0, the spread kept)."""
    palm = np.asarray(palm2obj, float)
    q = np.asarray(joints, float).copy()
    if control == "backoff":
        palm = palm @ make_transform(np.eye(3), np.array([0.0, 0.0, -backoff]))
    elif control == "open":
        q[list(flexion)] = 0.0
    elif control != "grasp":
        raise ValueError(f"unknown hold control {control!r} (expected grasp, backoff or open)")
    return palm, q
