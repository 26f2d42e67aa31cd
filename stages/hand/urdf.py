"""Write a hand as URDF: the same frames, limits and collision primitives as the numpy model.

Links carry their collision primitives (also used as visuals) and a box inertial from the
primitives' bounding box with the link's mass. Each distal joint gets a ``<mimic>`` of its
proximal joint (multiplier = the coupling ratio) for tools that honour it; **pybullet ignores
``<mimic>``**, so a simulator must drive the distal joints itself with
:func:`fgs.hand.coupling.finger_drive`. The F1/F2 spread joints are likewise both actuated.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from fgs.geometry.transforms import apply
from fgs.hand.model import HandModel, Shape

_COLOURS = {"palm": "0.25 0.25 0.28 1", "knuckle": "0.55 0.55 0.6 1",
            "proximal": "0.7 0.7 0.75 1", "distal": "0.85 0.6 0.3 1"}
#: Effort (N m) and velocity (rad/s) limits written to the URDF; plausible for the BH8 drives
#: (FACTS §3: the fingertip torque sensor's +-1 N m range).
EFFORT, VELOCITY = 5.0, 2.0


def _fmt(v) -> str:
    return " ".join(f"{float(x) + 0.0:.17g}" for x in np.ravel(v))


def matrix_rpy(r: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw of a rotation matrix (inverse of ``rpy_matrix``)."""
    pitch = np.arcsin(-np.clip(r[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-9:
        roll = np.arctan2(r[2, 1], r[2, 2])
        yaw = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = np.arctan2(-r[0, 1], r[1, 1])
    return np.array([roll, pitch, yaw])


def _origin(t: np.ndarray) -> str:
    return f'<origin xyz="{_fmt(t[:3, 3])}" rpy="{_fmt(matrix_rpy(t[:3, :3]))}"/>'


def _geometry(s: Shape) -> str:
    if s.type == "box":
        return f'<box size="{_fmt(s.size)}"/>'
    if s.type == "cylinder":
        return f'<cylinder radius="{s.radius:.9g}" length="{s.length:.9g}"/>'
    return f'<sphere radius="{s.radius:.9g}"/>'


def shape_corners(s: Shape) -> np.ndarray:
    """(8, 3) corners of the shape's bounding box in the link frame, m."""
    if s.type == "box":
        h = np.asarray(s.size) / 2
    elif s.type == "cylinder":
        h = np.array([s.radius, s.radius, s.length / 2])
    else:
        h = np.full(3, s.radius)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return apply(s.shape2link, signs * h)


def _inertial(mass: float, shapes: tuple[Shape, ...]) -> str:
    if shapes:
        pts = np.concatenate([shape_corners(s) for s in shapes])
        lo, hi = pts.min(0), pts.max(0)
    else:
        lo, hi = np.full(3, -0.01), np.full(3, 0.01)
    c, d = (lo + hi) / 2, hi - lo
    # Solid box of the bounding extents: plausible, positive definite, not CAD-accurate.
    ixx, iyy, izz = (mass / 12.0) * np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2,
                                              d[0] ** 2 + d[1] ** 2])
    return (f'    <inertial><origin xyz="{_fmt(c)}" rpy="0 0 0"/><mass value="{mass:.9g}"/>'
            f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/>'
            "</inertial>")


def _colour(name: str) -> str:
    for key, rgba in _COLOURS.items():
        if key in name:
            return rgba
    return "0.6 0.6 0.6 1"


def urdf_text(hand: HandModel) -> str:
    """The URDF document of ``hand`` as a string."""
    lines = ['<?xml version="1.0"?>',
             f"<!-- written by fgs.hand.urdf from {Path(hand.source).name}; do not edit -->",
             f"<robot name={quoteattr(hand.name)}>"]
    for link in hand.links:
        lines.append(f"  <link name={quoteattr(link.name)}>")
        lines.append(_inertial(link.mass, link.shapes))
        for i, s in enumerate(link.shapes):
            geom = _geometry(s)
            lines.append(f'    <visual name="{link.name}_{i}">{_origin(s.shape2link)}'
                         f"<geometry>{geom}</geometry><material name=\"{link.name}_mat\">"
                         f'<color rgba="{_colour(link.name)}"/></material></visual>')
            lines.append(f'    <collision name="{link.name}_{i}">{_origin(s.shape2link)}'
                         f"<geometry>{geom}</geometry></collision>")
        lines.append("  </link>")
    mimic_of = {f.distal: f.proximal for f in hand.fingers}
    for ji, j in enumerate(hand.joints):
        lines.append(f'  <joint name={quoteattr(j.name)} type="revolute">')
        lines.append(f"    <parent link={quoteattr(hand.links[j.parent].name)}/>")
        lines.append(f"    <child link={quoteattr(hand.links[j.child].name)}/>")
        lines.append(f"    {_origin(j.origin)}")
        lines.append(f'    <axis xyz="{_fmt(j.axis)}"/>')
        lines.append(f'    <limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" '
                     f'effort="{EFFORT}" velocity="{VELOCITY}"/>')
        lines.append('    <dynamics damping="0.1" friction="0.0"/>')
        if ji in mimic_of:
            lines.append(f"    <mimic joint={quoteattr(hand.joints[mimic_of[ji]].name)} "
                         f'multiplier="{hand.distal_ratio:.9g}" offset="0"/>')
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(hand: HandModel, path: str | Path) -> Path:
    """Write ``hand`` as a URDF file at ``path`` (atomically); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(urdf_text(hand))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; a URDF is a shareable file
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
