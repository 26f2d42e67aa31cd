"""``fgs extract`` without the CLI: object spec -> (FingertipSpace, Provenance).

Kept apart from the click command so notebooks, ``fgs eval`` and benchmarks can run the same
path (catalogue lookup, loading, sampling, normals, extraction, provenance).
"""

from __future__ import annotations

import numpy as np

from fgs.config import PipelineConfig
from fgs.errors import NoResultError
from fgs.extract.cloud import object_cloud
from fgs.extract.core import REASONS, FingertipSpace, extract_units
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.provenance import InputRef, Provenance
from fgs.rng import run_rng


def smallest_radius(cfg: PipelineConfig, radius: float) -> float:
    """The radius the sampled cloud must serve: the smallest configured size (or ``radius``)."""
    return min([radius, *cfg.fingertips.values()])


def extract_config(cfg: PipelineConfig, label: str, radius: float,
                   viewpoint: np.ndarray | None = None) -> dict:
    """The configuration an extract artifact records (its freshness key for reruns)."""
    return {"extract": cfg.section("extract"), "fingertips": cfg.section("fingertips"),
            "fingertip": {"name": label, "radius": radius},
            "viewpoint": None if viewpoint is None else [float(v) for v in viewpoint]}


def run_extract(
    cfg: PipelineConfig,
    object_spec: str,
    radius: float,
    label: str = "",
    viewpoint: np.ndarray | None = None,
) -> tuple[FingertipSpace, Provenance]:
    """Resolve, load and sample ``object_spec``, then extract units for a disc of ``radius`` m.

    viewpoint : (3,) m, object frame — the sensor position, used to orient estimated normals
    of a cloud that has none (ignored for meshes and clouds with normals).

    Raises :class:`NoResultError` when no candidate becomes a unit (naming the reasons).
    """
    source = resolve_object(cfg, object_spec)
    geometry = load_object(source.path, source.scale)
    points, normals, normals_source = object_cloud(
        geometry, smallest_radius(cfg, radius), cfg.extract, run_rng(cfg.seed, "extract.sample"),
        viewpoint=viewpoint,
    )
    space = extract_units(points, normals, radius, cfg.extract, normals_source=normals_source,
                          rng=run_rng(cfg.seed, "extract.candidates"))
    if space.n_units == 0:
        counts = space.reason_counts()
        why = ", ".join(f"{counts[k]} {k}" for k in REASONS[1:] if counts[k])
        raise NoResultError(
            f"no fingertip units found on {source.name} for r = {radius * 1e3:.4g} mm: "
            f"{len(space.candidates)} candidates from {len(points)} points, rejected as "
            f"{why or 'nothing'} (see the extract section of pipeline.yaml)"
        )
    provenance = Provenance(
        stage="extract",
        config=extract_config(cfg, label, radius, viewpoint),
        seed=cfg.seed,
        inputs=(InputRef.of("object", source.path),),
        object=source.provenance(),
    )
    return space, provenance
