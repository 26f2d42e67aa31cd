"""``fingertips.h5`` (kind ``fingertips``): an object's cloud and its fingertip units.

Written by ``fgs extract``, read by ``fgs hierarchy``. Root attributes: the provenance of
:mod:`fgs.artifacts.core` plus

=====================  ======================================================================
``radius``             float, fingertip disc radius r, m
``spacing``            float, candidate spacing s, m
``object_radius``      float, L = max ‖p − c‖ over the cloud, m
``normals_source``     str: ``mesh``, ``file``, ``estimated-viewpoint``, ``estimated-consistent``,
                       ``depth-image``, ``pca-towards-camera`` (virtual-sensor scans)
``fingertip``          str, the fingertip size's name (``r1``, ``r2`` or ``0.015m``)
``ridge_fallback``     bool, the units include convex ridges because without them no triple
                       was in force closure (``extract.strip_ridge: fallback``; absent in
                       files written before it existed: False)
=====================  ======================================================================

Datasets (object frame; lengths in m; normals unit, pointing **outward**):

==================================  =========  =======  ===================================
``cloud/points``                    (n, 3)     float64  the object's point cloud
``cloud/normals``                   (n, 3)     float64  its normals
``centroid``                        (3,)       float64  cloud centroid c (centre of mass)
``candidates/index``                (m,)       int64    candidate indices into cloud/points
``candidates/reason``               (m,)       int8     0 accepted, else the rejecting criterion;
                                                        attribute ``names`` = JSON list of codes
``candidates/n_neighbours``         (m,)       int64    front-facing cloud points within r
``candidates/planarity``            (m,)       float64  std of signed distances / r
``candidates/normal_spread_deg``    (m,)       float64  RMS angle to the unit normal, degrees
``candidates/centroid_offset``      (m,)       float64  projected neighbourhood centroid / r
``candidates/max_gap_deg``          (m,)       float64  largest azimuthal gap of the outer ring
``units/positions``                 (u, 3)     float64  unit positions p_i (cloud points)
``units/normals``                   (u, 3)     float64  unit normals (mean neighbourhood normal)
``units/candidate``                 (u,)       int64    index of each unit into candidates
``units/scan_border``               (u,)       bool     the unit's disc holds a scan-border point
                                                        (False for a complete cloud)
``candidates/support_mode``         (m,)       int8     how an accepted disc is supported: 0 disc,
                                                        1 strip, 2 scan border (``names`` attr.)
``cloud/scan_border``               (n,)       bool     point on a scan border (partial scans)
``reserve/positions``               (v, 3)     float64  convex-ridge units held in reserve
                                                        (``extract.ridge_reserve``), placed as
                                                        the units are; v = 0: none
``reserve/normals``                 (v, 3)     float64  their normals
``reserve/candidate``               (v,)       int64    index of each into candidates
==================================  =========  =======  ===================================

The last six datasets are absent in files written before they existed; they read as
False / 0 (disc) / empty.
"""

from __future__ import annotations

import json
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
from fgs.extract.core import REASONS, FingertipSpace
from fgs.extract.support import SUPPORT_MODES

KIND = "fingertips"
SCHEMA_VERSION = 1

_STATS = ("n_neighbours", "planarity", "normal_spread_deg", "centroid_offset", "max_gap_deg")


def write(path: str | Path, space: FingertipSpace, provenance: Provenance,
          fingertip: str = "") -> Path:
    """Write ``space`` atomically to ``path``."""

    def fill(f: h5py.File) -> None:
        f.attrs["radius"] = float(space.radius)
        f.attrs["spacing"] = float(space.spacing)
        f.attrs["object_radius"] = float(space.object_radius)
        f.attrs["normals_source"] = space.normals_source
        f.attrs["fingertip"] = fingertip
        f.attrs["ridge_fallback"] = bool(space.ridge_fallback)
        cloud = f.create_group("cloud")
        write_array(cloud, "points", space.points, unit="m", frame="object")
        write_array(cloud, "normals", space.normals, frame="object", doc="unit, outward")
        write_array(f, "centroid", space.centroid, unit="m", frame="object")
        cand = f.create_group("candidates")
        write_array(cand, "index", space.candidates.astype(np.int64))
        ds = write_array(cand, "reason", space.reason.astype(np.int8))
        ds.attrs["names"] = json.dumps(list(REASONS))
        for name in _STATS:
            write_array(cand, name, getattr(space, name))
        units = f.create_group("units")
        write_array(units, "positions", space.unit_positions, unit="m", frame="object")
        write_array(units, "normals", space.unit_normals, frame="object", doc="unit, outward")
        write_array(units, "candidate", space.unit_candidate.astype(np.int64))
        write_array(units, "scan_border", space.unit_scan_border.astype(bool))
        ds = write_array(cand, "support_mode", space.support_mode.astype(np.int8))
        ds.attrs["names"] = json.dumps(list(SUPPORT_MODES))
        write_array(cloud, "scan_border", space.scan_border.astype(bool))
        reserve = f.create_group("reserve")
        write_array(reserve, "positions", space.reserve_positions.reshape(-1, 3), unit="m",
                    frame="object")
        write_array(reserve, "normals", space.reserve_normals.reshape(-1, 3), frame="object",
                    doc="unit, outward")
        write_array(reserve, "candidate", space.reserve_candidate.astype(np.int64))

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def read(path: str | Path, *, check_fresh: bool = True) -> tuple[FingertipSpace, Provenance]:
    """The fingertip space and provenance stored in ``path`` (kind/version/freshness checked)."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        require_attrs(f, path, ("radius", "spacing", "object_radius"))
        for group in ("cloud", "candidates", "units"):
            if group not in f:
                raise ArtifactError(f"{path}: group /{group} is missing")
        cand = f["candidates"]
        space = FingertipSpace(
            points=read_array(f["cloud"], "points", np.float64),
            normals=read_array(f["cloud"], "normals", np.float64),
            normals_source=attr_str(f.attrs, "normals_source"),
            radius=float(f.attrs["radius"]),
            spacing=float(f.attrs["spacing"]),
            candidates=read_array(cand, "index", np.int64),
            reason=read_array(cand, "reason", np.int8),
            unit_positions=read_array(f["units"], "positions", np.float64),
            unit_normals=read_array(f["units"], "normals", np.float64),
            unit_candidate=read_array(f["units"], "candidate", np.int64),
            centroid=read_array(f, "centroid", np.float64),
            object_radius=float(f.attrs["object_radius"]),
            **{name: read_array(cand, name, np.int64 if name == "n_neighbours" else np.float64)
               for name in _STATS},
            support_mode=_optional(cand, "support_mode", np.int8, len(cand["index"])),
            scan_border=_optional(f["cloud"], "scan_border", bool, f["cloud/points"].shape[0]),
            unit_scan_border=_optional(f["units"], "scan_border", bool,
                                       f["units/positions"].shape[0]),
            ridge_fallback=bool(f.attrs.get("ridge_fallback", False)),
            **_reserve(f),
        )
    _check_space(space, str(path))
    return space, prov


def _check_space(space: FingertipSpace, path: str) -> None:
    """Shapes, finiteness and index ranges the hierarchy relies on."""
    n = len(space.points)
    if n == 0:
        raise ArtifactError(f"{path}: /cloud/points is empty")
    require(space.points, f"{path}: /cloud/points", (None, 3), finite=True)
    require(space.normals, f"{path}: /cloud/normals", (n, 3), finite=True)
    require(space.candidates, f"{path}: /candidates/index", (None,), index_range=(0, n))
    m = len(space.candidates)
    require(space.reason, f"{path}: /candidates/reason", (m,), index_range=(0, len(REASONS)))
    for name in _STATS:
        require(getattr(space, name), f"{path}: /candidates/{name}", (m,))
    u = len(space.unit_positions)
    require(space.unit_positions, f"{path}: /units/positions", (None, 3), finite=True)
    require(space.unit_normals, f"{path}: /units/normals", (u, 3), finite=True)
    require(space.unit_candidate, f"{path}: /units/candidate", (u,),
            index_range=(0, max(len(space.candidates), 1)))
    require(space.support_mode, f"{path}: /candidates/support_mode", (m,))
    require(space.scan_border, f"{path}: /cloud/scan_border", (n,))
    require(space.unit_scan_border, f"{path}: /units/scan_border", (u,))
    require(space.centroid, f"{path}: /centroid", (3,), finite=True)
    v = len(space.reserve_positions)
    require(space.reserve_positions, f"{path}: /reserve/positions", (None, 3), finite=True)
    require(space.reserve_normals, f"{path}: /reserve/normals", (v, 3), finite=True)
    require(space.reserve_candidate, f"{path}: /reserve/candidate", (v,),
            index_range=(0, max(len(space.candidates), 1)))
    for name, value in (("radius", space.radius), ("object_radius", space.object_radius),
                        ("spacing", space.spacing)):
        if not (np.isfinite(value) and value > 0):
            raise ArtifactError(f"{path}: attribute {name} = {value} is not a positive length")


def _reserve(f: h5py.File) -> dict[str, np.ndarray]:
    """The reserve's arrays (empty in files written before it existed)."""
    if "reserve" not in f:
        return {}
    g = f["reserve"]
    # shapes are checked with the rest (_check_space), so a malformed file fails on one line
    return {"reserve_positions": read_array(g, "positions", np.float64),
            "reserve_normals": read_array(g, "normals", np.float64),
            "reserve_candidate": read_array(g, "candidate", np.int64)}


def _optional(group: h5py.Group, name: str, dtype: type, n: int) -> np.ndarray:
    """A dataset added after schema 1 was fixed; zeros (False, disc) in older files."""
    return read_array(group, name, dtype) if name in group else np.zeros(n, dtype)


def fingertip_name(path: str | Path) -> str:
    """The fingertip size's name recorded by ``fgs extract`` (``r1``, ``r2``, ``0.015m``)."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        return attr_str(f.attrs, "fingertip")


def summary(path: str | Path) -> dict:
    """Headline figures for ``fgs inspect``."""
    with h5py.File(path, "r") as f:
        reason = f["candidates/reason"][()]
        counts = np.bincount(reason, minlength=len(REASONS))
        return {
            "n_points": int(f["cloud/points"].shape[0]),
            "n_candidates": int(len(reason)),
            "n_units": int(f["units/positions"].shape[0]),
            "n_reserve": int(f["reserve/positions"].shape[0]) if "reserve" in f else 0,
            "radius": float(f.attrs["radius"]),
            "spacing": float(f.attrs["spacing"]),
            "fingertip": attr_str(f.attrs, "fingertip"),
            "object_radius": float(f.attrs["object_radius"]),
            "normals_source": attr_str(f.attrs, "normals_source"),
            "rejected": {name: int(c) for name, c in zip(REASONS[1:], counts[1:], strict=True)},
        }
