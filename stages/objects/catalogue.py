"""Resolving an object argument: a catalogue name from pipeline.yaml, or a file path."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fgs.config import PipelineConfig
from fgs.errors import InputError
from fgs.provenance import file_sha256


@dataclass(frozen=True)
class ObjectSource:
    """name : catalogue name or the file stem; path : absolute file; scale : file units -> m."""

    name: str
    path: Path
    scale: float = 1.0

    def provenance(self) -> dict:
        return {"name": self.name, "path": str(self.path), "sha256": file_sha256(self.path),
                "scale": self.scale}


def resolve_object(cfg: PipelineConfig, spec: str | Path) -> ObjectSource:
    """A catalogue name (``bunny``), a path to a mesh/cloud file, or a ``.urdf`` whose mesh and
    scale are read (:func:`fgs.objects.urdf.urdf_mesh`; the object keeps the URDF's name)."""
    spec_s = str(spec)
    if spec_s in cfg.objects:
        entry = cfg.objects[spec_s]
        path = cfg.resolve(entry.path).resolve()
        if not path.is_file():
            raise InputError(
                f"object '{spec_s}' is in the catalogue but {path} is missing (run `make data` "
                "or `fgs data fetch`)"
            )
        return ObjectSource(spec_s, path, entry.scale)
    path = Path(spec_s).expanduser()
    if not path.exists():
        known = ", ".join(sorted(cfg.objects)) or "none"
        raise InputError(
            f"{spec_s} is neither a catalogue object ({known}) nor an existing mesh/cloud file"
        )
    if path.suffix.lower() == ".urdf":
        from fgs.objects.urdf import urdf_mesh

        mesh, scale = urdf_mesh(path)
        return ObjectSource(path.stem, mesh, scale)
    return ObjectSource(path.stem, path.resolve(), 1.0)
