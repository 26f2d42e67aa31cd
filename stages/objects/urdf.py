"""An object given as a URDF: the mesh file and scale of its link geometry.

Object datasets (pybullet_data's ``random_urdfs``, many simulation asset packs) ship each object
as a ``.urdf`` whose single link names a mesh and the factor from file units to metres::

    <mesh filename="000.obj" scale="0.015 0.015 0.015"/>

fgs reads the first ``<collision>`` mesh (else the first ``<visual>`` one); its filename is
relative to the URDF's directory (``package://`` prefixes are refused: there is no ROS package
path to resolve them against). Only a uniform scale is accepted: the stages take one factor.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from fgs.errors import InputError


def urdf_mesh(path: str | Path) -> tuple[Path, float]:
    """``(absolute mesh path, scale)`` of the URDF at ``path``; one-line errors otherwise."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"{path}: not a readable URDF ({exc.__class__.__name__}: {exc})") from None
    meshes = root.findall(".//collision/geometry/mesh") or root.findall(".//visual/geometry/mesh")
    if not meshes:
        raise InputError(f"{path}: the URDF has no <mesh> geometry (expected one object mesh)")
    mesh = meshes[0]
    name = mesh.get("filename", "")
    if not name or name.startswith("package://"):
        raise InputError(f"{path}: mesh filename {name!r} is not a path relative to the URDF")
    file = (path.parent / name.removeprefix("file://")).resolve()
    if not file.is_file():
        raise InputError(f"{path}: its mesh {file} does not exist")
    raw = (mesh.get("scale") or "1 1 1").split()
    try:
        factors = [float(v) for v in raw]
    except ValueError:
        factors = []
    if len(factors) == 1:
        factors *= 3
    if len(factors) != 3 or not all(f > 0 for f in factors):
        raise InputError(f"{path}: mesh scale {mesh.get('scale')!r} is not 1 or 3 positive numbers")
    if max(factors) - min(factors) > 1e-9 * max(factors):
        raise InputError(f"{path}: mesh scale {mesh.get('scale')!r} is not uniform "
                         "(fgs takes one factor for all axes)")
    return file, factors[0]
