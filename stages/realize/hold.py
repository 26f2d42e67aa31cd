"""The dynamic hold test's records and criterion (pure numpy; the simulation is
:mod:`fgs.realize.holdsim`, the only other pybullet module).

A realized grasp **holds** in one direction when, after the fingers squeeze and gravity then acts
along that direction for ``duration`` s, the object is within ``max_shift`` m and
``max_turn`` rad of its pose after the squeeze; it holds overall when it holds in all six
directions ``+x, -x, +y, -y, +z, -z`` (object frame), each tried from a fresh start.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: the six gravity directions, in order (object frame)
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
DIRECTION_VECTORS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                             float)


@dataclass(frozen=True)
class HoldConfig:
    """mass kg of the object; friction μ (the product of the two bodies' coefficients);
    force N, the bound of each finger joint's motor; gravity m/s²; squeeze_s / duration s;
    max_shift m and max_turn rad: the hold tolerance; control: ``''`` (the grasp as realized),
    ``backoff`` (palm 3 cm back along its approach) or ``open`` (fingers open)."""

    mass: float = 0.2
    friction: float = 0.5
    force: float = 5.0
    gravity: float = 9.81
    squeeze_s: float = 0.5
    duration: float = 1.0
    max_shift: float = 0.02
    max_turn: float = float(np.deg2rad(15.0))
    control: str = ""
    backoff: float = 0.03

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class HoldResult:
    """One grasp's test: ``run`` index; ``held`` (6,) bool per DIRECTIONS; ``shift`` (6,) m and
    ``turn`` (6,) rad of the object from its post-squeeze pose at the end; ``dropped_in_squeeze``
    (6,) bool: the object already moved beyond the tolerance while squeezing."""

    run: int
    held: np.ndarray
    shift: np.ndarray
    turn: np.ndarray

    @property
    def holds(self) -> bool:
        return bool(np.all(self.held))

    def to_dict(self) -> dict:
        return {"held": self.holds,
                "directions": {d: bool(h) for d, h in zip(DIRECTIONS, self.held, strict=True)},
                "shift_m": {d: float(s) for d, s in zip(DIRECTIONS, self.shift, strict=True)},
                "turn_rad": {d: float(t) for d, t in zip(DIRECTIONS, self.turn, strict=True)}}


def pose_change(start: np.ndarray, end: np.ndarray) -> tuple[float, float]:
    """``(shift m, turn rad)`` between two 4x4 object poses."""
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
