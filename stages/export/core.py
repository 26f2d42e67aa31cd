"""Grasps for a robot: the realized grasps of a ``grasps.h5`` as plain records (pure numpy).

One :class:`ExportedGrasp` per run that realized a grasp (its chosen attempt), everything in
the **object frame** (the frame of the object's file), SI units:

- ``palm2obj`` (4,4): the palm frame of the hand's URDF root link (Barrett DH orientation:
  origin on the mounting face, +z the approach towards the object); also as ``position`` (3,) m
  and ``quaternion_xyzw`` (4,) (ROS / pybullet order, w >= 0);
- ``pregrasp2obj`` (4,4): the same orientation backed off ``pregrasp_backoff`` m along -z of the
  palm (away from the object), the pose to move to before the straight approach;
- ``joints``: joint name -> rad, the names of the URDF ``fgs hand urdf`` writes;
- realized ``contacts`` / outward ``normals`` (3,3) F1..F3 (NaN where a pad is off) and the
  synthesized ``targets``; ``q``, ``stable``; the dynamic ``hold`` result when one was run.

:func:`to_json_dict` gives the JSON document the schema ``grasp_export.schema.json`` (beside this
module) describes; :func:`to_arrays` the same as stacked arrays for ``.npz``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgs.geometry.transforms import make_transform, matrix_to_quat, quat_wxyz_to_xyzw

#: the export format's version (``format_version`` in every file)
FORMAT_VERSION = 1
#: JSON Schema of the exported document
SCHEMA_PATH = Path(__file__).with_name("grasp_export.schema.json")
#: default pre-grasp distance (m): clears the open fingers' tips in front of the palm
DEFAULT_BACKOFF = 0.05


@dataclass(frozen=True)
class ExportedGrasp:
    """One realized grasp; see the module docstring for frames and units."""

    run: int
    attempt: int
    stable: bool
    q: float
    palm2obj: np.ndarray
    pregrasp2obj: np.ndarray
    joints: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    targets: np.ndarray
    hold: dict[str, Any] | None = None

    @property
    def position(self) -> np.ndarray:
        return self.palm2obj[:3, 3]

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        return quat_wxyz_to_xyzw(matrix_to_quat(self.palm2obj[:3, :3]))


@dataclass(frozen=True)
class GraspExport:
    """Every exported grasp of one grasps.h5 and where they came from.

    joint_names : URDF joint names, the order of every ``joints`` vector;
    provenance : object (name, sha256...), hand name and the grasps file's own sha256."""

    grasps: tuple[ExportedGrasp, ...]
    joint_names: tuple[str, ...]
    pregrasp_backoff: float
    provenance: dict[str, Any] = field(default_factory=dict)


def pregrasp(palm2obj: np.ndarray, backoff: float) -> np.ndarray:
    """(4,4) the palm pose moved ``backoff`` m back along its approach axis (palm -z)."""
    return np.asarray(palm2obj, float) @ make_transform(np.eye(3), np.array([0.0, 0.0, -backoff]))


def export_grasps(grasps: Any, joint_names: tuple[str, ...], *, backoff: float = DEFAULT_BACKOFF,
                  stable_only: bool = False, provenance: dict[str, Any] | None = None,
                  holds: dict[int, dict[str, Any]] | None = None) -> GraspExport:
    """The chosen attempt of every run of ``grasps`` (a :class:`fgs.artifacts.grasps.GraspSet`).

    ``holds``: run index -> hold result dict (see :mod:`fgs.realize.hold`), when one was run.
    """
    if backoff < 0:
        raise ValueError(f"pre-grasp backoff must be >= 0 m, got {backoff}")
    out = []
    offset = 0
    for i, run in enumerate(grasps.runs):
        rz = run.final
        if rz is not None and (run.stable or not stable_only):
            out.append(ExportedGrasp(
                run=i, attempt=offset + run.chosen, stable=bool(rz.stable), q=float(rz.q),
                palm2obj=np.asarray(rz.palm2obj, float),
                pregrasp2obj=pregrasp(rz.palm2obj, backoff),
                joints=np.asarray(rz.joints, float), contacts=np.asarray(rz.contacts, float),
                normals=np.asarray(rz.normals, float), targets=np.asarray(rz.targets, float),
                hold=(holds or {}).get(i)))
        offset += len(run.attempts)
    return GraspExport(tuple(out), tuple(joint_names), float(backoff), dict(provenance or {}))


def _rows(a: np.ndarray) -> list:
    """Nested lists with NaN as None (JSON has no NaN)."""
    a = np.asarray(a, float)
    return np.where(np.isfinite(a), a, None).tolist()


def _pose(t: np.ndarray) -> dict[str, Any]:
    return {"position": _rows(t[:3, 3]),
            "quaternion_xyzw": _rows(quat_wxyz_to_xyzw(matrix_to_quat(t[:3, :3]))),
            "matrix": _rows(t)}


def to_json_dict(export: GraspExport) -> dict[str, Any]:
    """The JSON document (plain dicts/lists; NaN -> null) of ``export``."""
    return {
        "format": "fgs-grasps",
        "format_version": FORMAT_VERSION,
        "frame": "object",
        "units": {"length": "m", "angle": "rad"},
        "quaternion_order": "xyzw",
        "palm_frame": "URDF root link of the hand; +z approaches the object",
        "pregrasp_backoff": export.pregrasp_backoff,
        "joint_names": list(export.joint_names),
        "provenance": export.provenance,
        "grasps": [
            {
                "run": g.run, "attempt": g.attempt, "stable": g.stable, "q": g.q,
                "palm": _pose(g.palm2obj), "pregrasp": _pose(g.pregrasp2obj),
                "joints": {n: float(v) for n, v in zip(export.joint_names, g.joints, strict=True)},
                "contacts": _rows(g.contacts), "normals": _rows(g.normals),
                "targets": _rows(g.targets), "hold": g.hold,
            }
            for g in export.grasps
        ],
    }


def to_arrays(export: GraspExport) -> dict[str, np.ndarray]:
    """Stacked arrays (G grasps) for ``.npz``: ``palm2obj (G,4,4)``, ``position (G,3)``,
    ``quaternion_xyzw (G,4)``, ``pregrasp2obj (G,4,4)``, ``joints (G,8)`` (``joint_names``
    order), ``contacts``/``normals``/``targets (G,3,3)``, ``q``, ``stable``, ``run``,
    ``hold_held (G,)`` (NaN: not tested), ``joint_names``, ``provenance`` (JSON text)."""
    import json

    gs = export.grasps
    n = len(export.joint_names)

    def stack(name: str, shape: tuple[int, ...]) -> np.ndarray:
        return np.array([getattr(g, name) for g in gs], float).reshape((-1,) + shape)

    return {
        "palm2obj": stack("palm2obj", (4, 4)),
        "position": stack("position", (3,)),
        "quaternion_xyzw": stack("quaternion_xyzw", (4,)),
        "pregrasp2obj": stack("pregrasp2obj", (4, 4)),
        "joints": stack("joints", (n,)),
        "contacts": stack("contacts", (3, 3)),
        "normals": stack("normals", (3, 3)),
        "targets": stack("targets", (3, 3)),
        "q": np.array([g.q for g in gs], float),
        "stable": np.array([g.stable for g in gs], bool),
        "run": np.array([g.run for g in gs], np.int64),
        "hold_held": np.array([np.nan if g.hold is None else float(g.hold["held"]) for g in gs]),
        "joint_names": np.array(export.joint_names, dtype=str),
        "pregrasp_backoff": np.array(export.pregrasp_backoff),
        "provenance": np.array(json.dumps(export.provenance, sort_keys=True)),
    }
