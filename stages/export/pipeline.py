"""``fgs export`` without the CLI: grasps.h5 -> a :class:`GraspExport` written to a file."""

from __future__ import annotations

from pathlib import Path

from fgs import __version__
from fgs.artifacts.core import file_sha256
from fgs.export.core import DEFAULT_BACKOFF, GraspExport, export_grasps
from fgs.export.io import FORMATS, write_export


def export_file(grasps_path: str | Path, output: str | Path, *, backoff: float = DEFAULT_BACKOFF,
                stable_only: bool = False) -> GraspExport:
    """Read ``grasps_path``, export its realized grasps, write ``output`` (.json / .npz)."""
    from fgs.artifacts import grasps as artifact
    from fgs.errors import InputError
    from fgs.hand import load_hand

    if Path(output).suffix not in FORMATS:
        raise InputError(f"export file {output} must end in .json or .npz")
    grasps, prov = artifact.read(grasps_path, check_fresh=False)
    hand = load_hand(grasps.hand)
    hand_ref = prov.input("hand")
    obj = dict(prov.object)
    provenance = {
        "object": {"name": str(obj.get("name", "")), "sha256": str(obj.get("sha256", "")),
                   "scale": float(obj.get("scale", 1.0))},
        "hand": {"name": grasps.hand, "urdf": "fgs hand urdf " + grasps.hand,
                 "sha256": hand_ref.sha256 if hand_ref else ""},
        "grasps_file": {"path": str(Path(grasps_path).resolve()), "sha256": file_sha256(grasps_path)},
        "fgs_version": __version__,
    }
    export = export_grasps(grasps, tuple(hand.joint_names), backoff=backoff,
                           stable_only=stable_only, provenance=provenance,
                           holds=artifact.holds_of(grasps_path))
    write_export(output, export)
    return export
