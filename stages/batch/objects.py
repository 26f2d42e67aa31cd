"""The OBJECTS of ``fgs batch``: catalogue names, files, directories and globs -> named objects.

- a catalogue name (``bunny``) is that object;
- a file is one object (mesh, cloud, or a ``.urdf`` whose mesh and scale are read);
- a directory is every object file below it, sorted; a mesh that a ``.urdf`` of its own folder
  names is taken through that URDF (with its scale), not a second time on its own;
- a pattern with ``*``, ``?`` or ``[`` is expanded as a glob (``**`` recursive), sorted.

Names are the catalogue name or the file stem, made unique by prefixing the parent folder (then a
counter), since they name the output folders ``DIR/<name>/<size>/``.
"""

from __future__ import annotations

import glob
from dataclasses import dataclass
from pathlib import Path

from fgs.config import PipelineConfig
from fgs.objects.load import CLOUD_SUFFIXES, MESH_SUFFIXES

SUFFIXES = frozenset((*MESH_SUFFIXES, *CLOUD_SUFFIXES, ".urdf", ".npz"))


@dataclass(frozen=True)
class BatchObject:
    """name : output folder name; spec : what ``resolve_object`` takes (name or file path)."""

    name: str
    spec: str


def _directory(path: Path) -> list[Path]:
    files = sorted(p for p in path.rglob("*") if p.is_file() and p.suffix.lower() in SUFFIXES)
    urdfs = [p for p in files if p.suffix.lower() == ".urdf"]
    taken: set[Path] = set()
    for u in urdfs:
        try:
            from fgs.objects.urdf import urdf_mesh

            taken.add(urdf_mesh(u)[0])
        except Exception:  # noqa: BLE001 - a bad URDF is reported when it runs, not here
            continue
    return [p for p in files if p.resolve() not in taken]


def expand_objects(cfg: PipelineConfig, specs: list[str] | tuple[str, ...]) -> list[BatchObject]:
    """The objects named by ``specs``, in order, each once. A spec matching nothing is kept as
    it is, so that running it reports the one-line error of ``resolve_object``."""
    found: list[tuple[str, str]] = []
    for spec in specs:
        if spec in cfg.objects:
            found.append((spec, spec))
            continue
        path = Path(spec).expanduser()
        if any(c in spec for c in "*?["):
            matches = sorted(Path(m) for m in glob.glob(str(path), recursive=True))
            files = [m for m in matches if m.is_file() and m.suffix.lower() in SUFFIXES]
            found += [(m.stem, str(m)) for m in files] or [(Path(spec).stem or spec, spec)]
        elif path.is_dir():
            found += [(p.stem, str(p)) for p in _directory(path)]
        else:
            found.append((path.stem or spec, spec))
    out: list[BatchObject] = []
    seen_specs: set[str] = set()
    names: set[str] = set()
    for name, spec in found:
        key = spec if spec in cfg.objects else str(Path(spec).resolve())
        if key in seen_specs:
            continue
        seen_specs.add(key)
        if name in names and spec not in cfg.objects:
            name = f"{Path(spec).resolve().parent.name}_{name}"
        base, k = name, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.add(name)
        out.append(BatchObject(name, spec))
    return out
