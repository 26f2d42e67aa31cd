"""Writing and reading grasp exports (``.json`` / ``.npz``), atomically (temp + rename).

The JSON layout is :func:`fgs.export.core.to_json_dict` and is described by the JSON Schema
``grasp_export.schema.json``; the ``.npz`` holds :func:`fgs.export.core.to_arrays`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fgs.artifacts.core import write_atomic
from fgs.errors import InputError
from fgs.export.core import SCHEMA_PATH, GraspExport, to_arrays, to_json_dict

FORMATS = (".json", ".npz")


def write_export(path: str | Path, export: GraspExport) -> Path:
    """Write ``export`` to ``path``; the suffix (.json or .npz) picks the format."""
    path = Path(path)
    if path.suffix not in FORMATS:
        raise InputError(f"export file {path} must end in .json or .npz")
    if path.suffix == ".json":
        text = json.dumps(to_json_dict(export), indent=1, allow_nan=False)
        return write_atomic(path, lambda tmp: Path(tmp).write_text(text + "\n"))

    def save(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **to_arrays(export))

    return write_atomic(path, save)


def load_schema() -> dict[str, Any]:
    """The JSON Schema of the ``.json`` export."""
    return json.loads(SCHEMA_PATH.read_text())
