"""Scanning a catalogue object with the virtual sensor, with provenance (shared by the CLI and eval)."""

from __future__ import annotations

from fgs.config import PipelineConfig
from fgs.errors import InputError
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.provenance import InputRef, Provenance
from fgs.rng import run_rng
from fgs.sensor.core import Scan, full_scan, partial_scan


def scan_stream(partial: bool) -> str:
    return "sensor.partial" if partial else "sensor.full"


def scan_object(cfg: PipelineConfig, object_spec: str, partial: bool = False,
                index: int = 0, views: int = 1, of: int = 1) -> tuple[Scan, Provenance]:
    """Full (multi-view) or partial scan of a mesh object, noise from (seed, index).

    A partial scan has the first ``views`` of ``of`` partial viewpoints (default: one view).
    """
    source = resolve_object(cfg, object_spec)
    geom = load_object(source.path, source.scale)
    if not geom.is_mesh:
        raise InputError(f"{source.path} is a point cloud; the virtual sensor scans triangle "
                         "meshes (obj/stl/ply with faces)")
    rng = run_rng(cfg.seed, f"{scan_stream(partial)}/{source.name}", index)
    if partial:
        record = partial_scan(geom.vertices, geom.faces, cfg.sensor, rng, views, of)
    else:
        record = full_scan(geom.vertices, geom.faces, cfg.sensor, rng)
    provenance = Provenance(
        stage="sensor", config={"sensor": cfg.section("sensor"), "partial": partial,
                                "index": index, "views": views, "of": of},
        seed=cfg.seed, inputs=(InputRef.of("object", source.path),), object=source.provenance())
    return record, provenance
