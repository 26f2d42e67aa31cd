"""``fgs inspect FILE [--json]``: a human summary of any fgs artifact."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

import click

from fgs.artifacts import KIND_MODULES
from fgs.artifacts.core import Provenance, corrupt_guard, peek_kind
from fgs.errors import ArtifactError


def inspect_artifact(path: Path) -> dict:
    """``kind``, ``schema_version``, ``provenance`` and the kind's headline figures."""
    kind, version = peek_kind(path)
    if kind not in KIND_MODULES:
        raise ArtifactError(f"{path} is an fgs artifact of unknown kind '{kind}'")
    module = importlib.import_module(KIND_MODULES[kind])
    import h5py

    with corrupt_guard(path):
        with h5py.File(path, "r") as f:
            prov = Provenance.from_attrs(f.attrs)
        out = {"kind": kind, "schema_version": version, "path": str(path)}
        out.update(module.summary(path))
        out["pipeline"] = pipeline_place(kind)
    out["provenance"] = {
        "stage": prov.stage,
        "fgs_version": prov.fgs_version,
        "created": prov.created,
        "seed": prov.seed,
        "object": dict(prov.object),
        "inputs": [ref.__dict__ for ref in prov.inputs],
        "config": dict(prov.config),
    }
    return out


def pipeline_place(kind: str) -> dict:
    """Where ``kind`` sits in the stage registry: the stage writing it and those reading it."""
    from fgs.registry import consumers, producer

    made = producer(kind)
    return {"stage": made.name if made else None, "order": made.order if made else None,
            "from": list(made.inputs) if made else [],
            "feeds": [s.name for s in consumers(kind)]}


def strict_json(value: Any) -> Any:
    """``value`` with every NaN or infinity as ``None`` and numpy scalars as Python numbers.

    Strict JSON has no NaN (a rate over zero successful runs is NaN): ``null`` stands for it.
    """
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return strict_json(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@click.command("inspect")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def command(file: Path, as_json: bool) -> None:
    """Summarise any fgs artifact FILE."""
    info = inspect_artifact(file)
    if as_json:
        click.echo(json.dumps(strict_json(info), indent=2, allow_nan=False, default=str))
        return
    prov = info.pop("provenance")
    place = info.pop("pipeline")
    click.echo(f"{info.pop('path')}: {info.pop('kind')} (schema v{info.pop('schema_version')})")
    for k, v in info.items():
        click.echo(f"  {k}: {v}")
    click.echo(f"  written by fgs {prov['stage']} {prov['fgs_version']} at {prov['created']}, "
               f"seed {prov['seed']}")
    if place["stage"]:
        feeds = ", ".join(f"fgs {s}" for s in place["feeds"]) or "nothing"
        click.echo(f"  pipeline: stage {place['order']} (fgs {place['stage']}, from "
                   f"{' + '.join(place['from'])}), feeds {feeds}")
    if prov["object"]:
        click.echo(f"  object: {prov['object'].get('name', '?')} ({prov['object'].get('path', '')})")
    for ref in prov["inputs"]:
        click.echo(f"  input {ref['role']}: {ref['path']} (sha256 {ref['sha256'][:12]}…)")
