"""The hand description: loading and validating ``data/hands/<name>.yaml`` into a ``HandModel``.

A hand is a kinematic tree of links joined by revolute joints (URDF semantics: every link frame
is its joint frame, ``child2parent = origin(xyz, rpy) @ rot(axis, q)``), a list of fingers
(spread / proximal / distal joint names, order F1, F2, F3), the distal coupling law, the pad
(inner face of each distal link) and collision primitives per link. Numbers in the file are
metres and degrees (keys ending in ``_deg``); the model holds radians.

The methods (``fk``, ``signed_distance``, ``self_collision``...) live in their own modules
(:mod:`fgs.hand.kinematics`, :mod:`fgs.hand.shapes`); ``HandModel`` binds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fgs.errors import InputError
from fgs.geometry.transforms import make_transform, rot_axis_angle, rpy_matrix

#: Where named hands live (``load_hand("barrett_bh8_282")``): package data, so an installed fgs
#: finds them too (in a clone the files are links to data/hands/).
HANDS_DIR = Path(__file__).resolve().parent / "hands"

#: The joint order of every joint vector ``(..., 8)`` in fgs (Barrett BH8-282).
JOINT_NAMES: tuple[str, ...] = (
    "f1_spread", "f1_proximal", "f1_distal",
    "f2_spread", "f2_proximal", "f2_distal",
    "f3_proximal", "f3_distal",
)

SHAPE_TYPES = ("box", "cylinder", "sphere")


@dataclass(frozen=True)
class Shape:
    """A collision primitive. ``shape2link (4,4)``; box ``size (3,)`` full extents m;
    cylinder ``radius``, ``length`` along the shape's z (URDF convention); sphere ``radius``."""

    type: str
    shape2link: np.ndarray
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0


@dataclass(frozen=True)
class Capsule:
    """A self-collision envelope: segment ``a``–``b`` (3,) m in the link frame, ``radius`` m."""

    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class Link:
    name: str
    mass: float
    shapes: tuple[Shape, ...]
    capsules: tuple[Capsule, ...]


@dataclass(frozen=True)
class Joint:
    """A revolute joint; ``origin (4,4)`` child-at-zero to parent, ``axis (3,)`` unit, limits rad."""

    name: str
    parent: int
    child: int
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float


@dataclass(frozen=True)
class Finger:
    """Joint indices into ``JOINT_NAMES`` (``spread = -1`` for F3) and the distal link index."""

    name: str
    spread: int
    proximal: int
    distal: int
    distal_link: int


@dataclass(frozen=True)
class Pad:
    """The distal link's inner face. ``face2link (4,4)``: x along the face (u), y the outward
    face normal (v), z across; the pad centre is at ``(centre_u, offset, 0)`` in that frame."""

    face2link: np.ndarray
    face_angle: float
    offset: float
    length: float
    width: float
    centre_u: float


@dataclass(frozen=True, eq=False)
class HandModel:
    """A loaded, validated hand. Link 0 is the palm (the root); joint ``i`` is ``JOINT_NAMES[i]``."""

    name: str
    description: str
    source: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    fingers: tuple[Finger, ...]
    distal_ratio: float
    spread_joints: tuple[int, ...]
    pad: Pad

    # --- names and limits -------------------------------------------------------------------
    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def pad_links(self) -> tuple[int, ...]:
        """Indices of the distal links (the pads), finger order F1, F2, F3."""
        return tuple(f.distal_link for f in self.fingers)

    @property
    def lower(self) -> np.ndarray:
        """(8,) lower joint limits, rad."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """(8,) upper joint limits, rad."""
        return np.array([j.upper for j in self.joints])

    def within_limits(self, joints: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """(...,) bool: every joint of ``joints (..., 8)`` within its limits."""
        q = np.asarray(joints, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)

    def clip(self, joints: np.ndarray) -> np.ndarray:
        """``joints (..., 8)`` clipped to the limits."""
        return np.clip(np.asarray(joints, dtype=float), self.lower, self.upper)

    # --- bound algorithms (implemented in their own modules) ------------------------------------
    def fk(self, joints: np.ndarray):  # -> fgs.hand.kinematics.HandPose
        """Forward kinematics of ``joints (K, 8)`` (see :func:`fgs.hand.kinematics.fk`)."""
        from fgs.hand.kinematics import fk

        return fk(self, joints)

    def signed_distance(self, points_palm: np.ndarray, link_frames: np.ndarray) -> np.ndarray:
        """``(n_links, n)`` signed distance, m, of palm-frame points to each link's shapes
        (negative inside) for one posture ``link_frames (n_links, 4, 4)``."""
        from fgs.hand.shapes import signed_distance

        return signed_distance(self, points_palm, link_frames)

    def self_collision(self, link_frames: np.ndarray) -> np.ndarray:
        """``(K,)`` bool: some non-adjacent link pair overlaps, ``link_frames (K, n_links, 4, 4)``."""
        from fgs.hand.shapes import self_collision

        return self_collision(self, link_frames)


# --- loading ------------------------------------------------------------------------------------
class _Reader:
    """Field access with one-line errors naming the file and the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, msg: str) -> InputError:
        return InputError(f"hand file {self.source}: {msg}")

    def get(self, node: Any, key: str, where: str, default: Any = ...) -> Any:
        if not isinstance(node, dict):
            raise self.fail(f"{where} must be a mapping")
        if key not in node:
            if default is ...:
                raise self.fail(f"missing field {where}.{key}" if where else f"missing field {key}")
            return default
        return node[key]

    def number(self, node: Any, key: str, where: str, default: Any = ..., *,
               positive: bool = False, nonneg: bool = False) -> float:
        v = self.get(node, key, where, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(f"{where}.{key} = {v!r} must be a finite number")
        if positive and not v > 0:
            raise self.fail(f"{where}.{key} = {v!r} must be > 0 (a length or mass)")
        if nonneg and v < 0:
            raise self.fail(f"{where}.{key} = {v!r} must be >= 0")
        return float(v)

    def vec(self, node: Any, key: str, where: str, default: Any = ..., *,
            positive: bool = False) -> np.ndarray:
        v = self.get(node, key, where, default)
        ok = isinstance(v, (list, tuple)) and len(v) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        if not ok:
            raise self.fail(f"{where}.{key} = {v!r} must be a list of 3 numbers")
        arr = np.array(v, dtype=float)
        if positive and not np.all(arr > 0):
            raise self.fail(f"{where}.{key} = {v!r} must be > 0 (lengths)")
        return arr


def _pose(r: _Reader, node: dict, where: str) -> np.ndarray:
    xyz = r.vec(node, "xyz", where, [0.0, 0.0, 0.0])
    rpy = np.radians(r.vec(node, "rpy_deg", where, [0.0, 0.0, 0.0]))
    return make_transform(rpy_matrix(*rpy), xyz)


def _read_pad(r: _Reader, node: Any) -> Pad:
    angle = math.radians(r.number(node, "face_angle_deg", "pad"))
    face2link = make_transform(rot_axis_angle(np.array([0.0, 0, 1]), np.asarray(angle)),
                               np.zeros(3))
    return Pad(
        face2link=face2link,
        face_angle=angle,
        offset=r.number(node, "offset", "pad", positive=True),
        length=r.number(node, "length", "pad", positive=True),
        width=r.number(node, "width", "pad", positive=True),
        centre_u=r.number(node, "centre_u", "pad", nonneg=True),
    )


def _read_link(r: _Reader, name: str, node: Any, face2link: np.ndarray) -> Link:
    where = f"links.{name}"
    mass = r.number(node, "mass", where, positive=True)
    shapes = []
    for i, s in enumerate(r.get(node, "collision", where, []) or []):
        w = f"{where}.collision[{i}]"
        kind = r.get(s, "type", w)
        if kind not in SHAPE_TYPES:
            raise r.fail(f"{w}.type = {kind!r} is not one of {', '.join(SHAPE_TYPES)}")
        pose = _pose(r, s, w)
        if r.get(s, "frame", w, "link") == "face":
            pose = face2link @ pose
        if kind == "box":
            shapes.append(Shape("box", pose, size=tuple(r.vec(s, "size", w, positive=True))))
        elif kind == "cylinder":
            shapes.append(Shape("cylinder", pose, radius=r.number(s, "radius", w, positive=True),
                                length=r.number(s, "length", w, positive=True)))
        else:
            shapes.append(Shape("sphere", pose, radius=r.number(s, "radius", w, positive=True)))
    capsules = []
    for i, c in enumerate(r.get(node, "capsules", where, []) or []):
        w = f"{where}.capsules[{i}]"
        a, b = r.vec(c, "a", w), r.vec(c, "b", w)
        if r.get(c, "frame", w, "link") == "face":
            a, b = face2link[:3, :3] @ a, face2link[:3, :3] @ b
        capsules.append(Capsule(a, b, r.number(c, "radius", w, positive=True)))
    return Link(name, mass, tuple(shapes), tuple(capsules))


def parse_hand(data: Any, source: str) -> HandModel:
    """Validate the parsed YAML ``data`` of a hand file into a :class:`HandModel`."""
    r = _Reader(source)
    if not isinstance(data, dict):
        raise r.fail("expected a mapping at the top level")
    name = str(r.get(data, "name", ""))
    pad = _read_pad(r, r.get(data, "pad", ""))
    links_node = r.get(data, "links", "")
    if not isinstance(links_node, dict) or not links_node:
        raise r.fail("links must be a non-empty mapping of link name -> link")
    joints_node = r.get(data, "joints", "")
    if not isinstance(joints_node, list):
        raise r.fail("joints must be a list")
    names = [r.get(j, "name", f"joints[{i}]") for i, j in enumerate(joints_node)]
    if tuple(names) != JOINT_NAMES:
        raise r.fail(f"joints must be, in this order, {', '.join(JOINT_NAMES)} (got "
                     f"{', '.join(map(str, names))})")
    for i, j in enumerate(joints_node):
        for role in ("parent", "child"):
            ln = r.get(j, role, f"joints[{i}] ({names[i]})")
            if ln not in links_node:
                raise r.fail(f"joints[{i}] ({names[i]}).{role} = {ln!r} is not a link under links")
    root = [n for n in links_node if n not in {r.get(j, "child", "joints") for j in joints_node}]
    if len(root) != 1:
        raise r.fail(f"expected exactly one root link (not a joint's child), got {root}")
    # Links in tree order (parents before children) so FK can run in one pass.
    order = [root[0]]
    joints: list[Joint] = []
    pending = list(enumerate(joints_node))
    parsed: dict[int, Joint] = {}
    while pending:
        progressed = False
        for item in list(pending):
            i, j = item
            w = f"joints[{i}] ({names[i]})"
            parent, child = r.get(j, "parent", w), r.get(j, "child", w)
            for ln in (parent, child):
                if ln not in links_node:
                    raise r.fail(f"{w} names link {ln!r}, which is not under links")
            if parent not in order:
                continue
            if child in order:
                raise r.fail(f"{w}: link {child!r} has two parents")
            order.append(child)
            axis = r.vec(j, "axis", w)
            if not np.linalg.norm(axis) > 0:
                raise r.fail(f"{w}.axis must be non-zero")
            lo = math.radians(r.number(j, "lower_deg", w))
            hi = math.radians(r.number(j, "upper_deg", w))
            if not lo <= hi:
                raise r.fail(f"{w}: lower_deg must be <= upper_deg")
            parsed[i] = Joint(names[i], order.index(parent), order.index(child), _pose(r, j, w),
                              axis / np.linalg.norm(axis), lo, hi)
            pending.remove(item)
            progressed = True
        if not progressed:
            raise r.fail("joints do not form a tree rooted at the root link")
    joints = [parsed[i] for i in range(len(joints_node))]
    links = tuple(_read_link(r, n, links_node[n], pad.face2link) for n in order)
    if set(order) != set(links_node):
        raise r.fail(f"links not connected to the tree: {sorted(set(links_node) - set(order))}")

    jidx = {n: i for i, n in enumerate(JOINT_NAMES)}
    fingers = []
    fnodes = r.get(data, "fingers", "")
    if not isinstance(fnodes, list) or len(fnodes) != 3:
        raise r.fail("fingers must be a list of 3 fingers (F1, F2, F3)")
    for k, f in enumerate(fnodes):
        w = f"fingers[{k}]"
        idx = {}
        for role in ("spread", "proximal", "distal"):
            jn = r.get(f, role, w)
            if jn is None and role == "spread":
                idx[role] = -1
                continue
            if jn not in jidx:
                raise r.fail(f"{w}.{role} = {jn!r} is not a joint name")
            idx[role] = jidx[jn]
        fingers.append(Finger(str(r.get(f, "name", w)), idx["spread"], idx["proximal"],
                              idx["distal"], joints[idx["distal"]].child))
    coupling = r.get(data, "coupling", "")
    ratio = r.number(coupling, "distal_ratio", "coupling", positive=True)
    spread = r.get(coupling, "spread_joints", "coupling")
    if not isinstance(spread, list) or any(s not in jidx for s in spread):
        raise r.fail(f"coupling.spread_joints = {spread!r} must list joint names")
    return HandModel(
        name=name,
        description=str(data.get("description", "")),
        source=source,
        links=links,
        joints=tuple(joints),
        fingers=tuple(fingers),
        distal_ratio=ratio,
        spread_joints=tuple(jidx[s] for s in spread),
        pad=pad,
    )


def hand_path(name_or_path: str | Path) -> Path:
    """The YAML file of a hand name (``data/hands/<name>.yaml``) or an explicit path."""
    spec = str(name_or_path)
    p = Path(spec).expanduser()
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise InputError(f"hand file {p} does not exist (expected a hand description .yaml)")
        return p
    candidate = HANDS_DIR / f"{spec}.yaml"
    if not candidate.is_file():
        known = ", ".join(sorted(q.stem for q in HANDS_DIR.glob("*.yaml"))) or "none"
        raise InputError(f"unknown hand {spec!r} (known hands: {known}; or give a .yaml path)")
    return candidate


def load_hand(name_or_path: str | Path = "barrett_bh8_282") -> HandModel:
    """Load and validate a hand by name (``data/hands/<name>.yaml``) or path."""
    path = hand_path(name_or_path)
    if path.stat().st_size > 1 << 20:
        raise InputError(f"hand file {path}: larger than 1 MiB (expected a hand description)")
    try:
        data = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError, ValueError):
        raise InputError(f"hand file {path}: not valid YAML (or not UTF-8 text)") from None
    try:
        return parse_hand(data, str(path))
    except (TypeError, KeyError, ValueError, AttributeError, IndexError) as exc:
        # parse_hand names what it checks; anything else is a file of the wrong structure.
        raise InputError(f"hand file {path}: not a valid hand description "
                         f"({exc.__class__.__name__}: {' '.join(str(exc).split())[:80]})") from None
