"""``hierarchy.h5`` (kind ``hierarchy``): the fingertip hierarchy over an object's units.

Written by ``fgs hierarchy`` from a ``fingertips.h5``; read by ``fgs plan``. Provenance: the
input ``fingertips`` file, and the fingertips file's ``object`` passed through (later stages
find the object's mesh from it). Root attributes besides the provenance:

=====================  ======================================================================
``alpha``              float, weight of the normal term of the unit distance
``linkage_method``     str, scipy linkage method (``ward``)
``object_radius``      float, L, m (the position scale of the distance)
``fingertip_radius``   float, r of the units, m ; ``fingertip`` str, its name (``r1``)
``n_levels``           int, number of levels l
=====================  ======================================================================

Datasets (object frame; lengths in m; normals unit, **outward**; CSR = ``*_indptr`` (m+1,)
int64 row pointers + an int64 index array):

===============================  ===========  =======  ======================================
``linkage``                      (u−1, 4)     float64  scipy linkage matrix over the units
``level_sizes``                  (l,)         int64    cells per level; [0] = u units
``centroid``                     (3,)         float64  cloud centroid c
``cloud/points``                 (n, 3)       float64  copy of the object's cloud
``cloud/normals``                (n, 3)       float64  its normals
``levels/<k>/positions``         (m_k, 3)     float64  representatives (units on level 0)
``levels/<k>/normals``           (m_k, 3)     float64  representative normals
``levels/<k>/parent``            (m_k,)       int64    cell on level k+1 (−1 on the top level)
``levels/<k>/children[_indptr]`` CSR          int64    cells on level k−1 (empty on level 0)
``levels/<k>/members[_indptr]``  CSR          int64    level-0 unit ids in each cell
``levels/<k>/neighbours[_indptr]`` CSR        int64    siblings ∪ cousins on level k, no self
``widened/``                     group                 only when the fingertips file holds a
                                                       reserve (``extract.ridge_reserve``): the
                                                       hierarchy over the units followed by the
                                                       reserve, as ``linkage``, ``level_sizes``
                                                       and ``levels/`` above (attribute
                                                       ``n_levels``); unit ids below u are the
                                                       units'
===============================  ===========  =======  ======================================
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from fgs.artifacts.core import (
    Provenance,
    attr_str,
    open_artifact,
    read_array,
    require,
    require_attrs,
    write_array,
    write_artifact,
)
from fgs.errors import ArtifactError
from fgs.hierarchy.core import Hierarchy, Level

KIND = "hierarchy"
SCHEMA_VERSION = 1

_LEVEL_FIELDS = ("positions", "normals", "parent", "children_indptr", "children",
                 "members_indptr", "members", "neighbours_indptr", "neighbours")


def write(
    path: str | Path,
    hierarchy: Hierarchy,
    provenance: Provenance,
    cloud: tuple[np.ndarray, np.ndarray],
    fingertip_radius: float,
    fingertip: str = "",
) -> Path:
    """Write the hierarchy and a copy of the cloud ``(points (n,3), normals (n,3))``."""

    def fill(f: h5py.File) -> None:
        f.attrs["alpha"] = float(hierarchy.alpha)
        f.attrs["linkage_method"] = hierarchy.method
        f.attrs["object_radius"] = float(hierarchy.object_radius)
        f.attrs["fingertip_radius"] = float(fingertip_radius)
        f.attrs["fingertip"] = fingertip
        _write_tree(f, hierarchy)
        write_array(f, "centroid", hierarchy.centroid, unit="m", frame="object")
        grp = f.create_group("cloud")
        write_array(grp, "points", cloud[0], unit="m", frame="object")
        write_array(grp, "normals", cloud[1], frame="object", doc="unit, outward")
        if hierarchy.widened is not None:
            _write_tree(f.create_group("widened"), hierarchy.widened)

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def _write_tree(g: h5py.Group, hierarchy: Hierarchy) -> None:
    """``n_levels``, ``linkage``, ``level_sizes`` and ``levels/`` of one hierarchy into ``g``."""
    g.attrs["n_levels"] = len(hierarchy.levels)
    write_array(g, "linkage", hierarchy.linkage)
    write_array(g, "level_sizes", np.asarray(hierarchy.level_sizes, np.int64))
    levels = g.create_group("levels")
    for k, level in enumerate(hierarchy.levels):
        lg = levels.create_group(str(k))
        for name in _LEVEL_FIELDS:
            write_array(lg, name, getattr(level, name))


def _read_tree(g: h5py.Group, path: str, where: str) -> tuple[tuple[Level, ...], np.ndarray]:
    """The checked levels and linkage stored in ``g`` (``where``: its name in messages)."""
    if "n_levels" not in g.attrs:
        raise ArtifactError(f"{path}: attribute {where}n_levels is missing")
    levels_grp = _need(g, path, "levels")
    levels = []
    for k in range(int(g.attrs["n_levels"])):
        lg = _need(levels_grp, path, str(k))
        levels.append(Level(**{
            name: read_array(lg, name, np.float64 if name in ("positions", "normals")
                             else np.int64)
            for name in _LEVEL_FIELDS}))
    _check_levels(levels, path, where)
    sizes = read_array(g, "level_sizes", np.int64)
    if sizes.tolist() != [len(level.positions) for level in levels]:
        raise ArtifactError(f"{path}: /{where}level_sizes {sizes.tolist()[:8]} does not match "
                            "the levels stored")
    n_units = len(levels[0].positions)
    linkage = require(read_array(g, "linkage", np.float64), f"{path}: /{where}linkage",
                      (max(n_units - 1, 0), 4), finite=True)
    return tuple(levels), linkage


def _need(f: h5py.File, path: str, what: str) -> h5py.Group:
    if what not in f:
        raise ArtifactError(f"{path}: group /{what} is missing")
    return f[what]


def _check_csr(level: Level, name: str, where: str, rows: int, targets: int) -> None:
    ptr = require(getattr(level, f"{name}_indptr"), f"{where}/{name}_indptr", (rows + 1,))
    idx = require(getattr(level, name), f"{where}/{name}", (None,), index_range=(0, targets))
    if ptr[0] != 0 or ptr[-1] != len(idx) or (np.diff(ptr) < 0).any():
        raise ArtifactError(f"{where}/{name}_indptr is not a row-pointer array over {name}")


def _check_levels(levels: list[Level], path: str, prefix: str = "") -> None:
    """Shapes, finiteness and every index of every level in range (the plan trusts them)."""
    if not levels:
        raise ArtifactError(f"{path}: the hierarchy /{prefix} has no levels")
    n_units = len(levels[0].positions)
    for k, level in enumerate(levels):
        where = f"{path}: /{prefix}levels/{k}"
        m = len(level.positions)
        require(level.positions, f"{where}/positions", (None, 3), finite=True)
        require(level.normals, f"{where}/normals", (m, 3), finite=True)
        above = len(levels[k + 1].positions) if k + 1 < len(levels) else 0
        require(level.parent, f"{where}/parent", (m,), index_range=(-1, max(above, 0)))
        below = len(levels[k - 1].positions) if k > 0 else 0
        _check_csr(level, "children", where, m, below)
        _check_csr(level, "members", where, m, n_units)
        _check_csr(level, "neighbours", where, m, m)


def read(path: str | Path, *, check_fresh: bool = True) -> tuple[Hierarchy, Provenance]:
    """The hierarchy and provenance stored in ``path`` (kind/version/freshness checked)."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        require_attrs(f, path, ("alpha", "object_radius", "n_levels", "fingertip_radius"))
        levels, linkage = _read_tree(f, str(path), "")
        centroid = require(read_array(f, "centroid", np.float64), f"{path}: /centroid", (3,),
                           finite=True)
        common = dict(centroid=centroid, object_radius=float(f.attrs["object_radius"]),
                      alpha=float(f.attrs["alpha"]), method=attr_str(f.attrs, "linkage_method"))
        widened = None
        if "widened" in f:
            wide_levels, wide_link = _read_tree(f["widened"], str(path), "widened/")
            n = len(levels[0].positions)
            if len(wide_levels[0].positions) < n or not np.array_equal(
                    wide_levels[0].positions[:n], levels[0].positions):
                raise ArtifactError(f"{path}: /widened/levels/0 does not begin with the units "
                                    "of /levels/0")
            widened = Hierarchy(levels=wide_levels, linkage=wide_link, **common)
        hierarchy = Hierarchy(levels=levels, linkage=linkage, widened=widened, **common)
    return hierarchy, prov


def read_cloud(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The object's cloud kept in the hierarchy: points (n, 3) m, normals (n, 3) outward."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        grp = _need(f, str(path), "cloud")
        points = require(read_array(grp, "points", np.float64), f"{path}: /cloud/points",
                         (None, 3), finite=True)
        normals = require(read_array(grp, "normals", np.float64), f"{path}: /cloud/normals",
                          (len(points), 3), finite=True)
        if len(points) == 0:
            raise ArtifactError(f"{path}: /cloud/points is empty")
        return points, normals


def fingertip_radius(path: str | Path) -> float:
    """r (m) of the units the hierarchy was built on."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        r = float(f.attrs["fingertip_radius"])
    if not 0 < r < 1:
        raise ArtifactError(f"{path}: fingertip_radius {r} is not a radius in m (0 < r < 1)")
    return r


def summary(path: str | Path) -> dict:
    """Headline figures for ``fgs inspect``."""
    with h5py.File(path, "r") as f:
        sizes = [int(s) for s in f["level_sizes"][()]]
        nb = [int(f[f"levels/{k}/neighbours"].shape[0]) for k in range(len(sizes))]
        return {
            "level_sizes": sizes,
            "n_units": sizes[0],
            "n_points": int(f["cloud/points"].shape[0]),
            "fingertip": attr_str(f.attrs, "fingertip"),
            "fingertip_radius": float(f.attrs["fingertip_radius"]),
            "alpha": float(f.attrs["alpha"]),
            "linkage_method": attr_str(f.attrs, "linkage_method"),
            "neighbour_edges_per_level": nb,
            "n_units_widened": (int(f["widened/level_sizes"][0]) if "widened" in f else 0),
        }
