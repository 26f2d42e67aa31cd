"""``fgs extract`` without the CLI: object spec -> (FingertipSpace, Provenance).

Kept apart from the click command so notebooks, ``fgs eval`` and benchmarks can run the same
path (catalogue lookup, loading, sampling, normals, extraction, provenance).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgs.config import PipelineConfig
from fgs.errors import InputError, NoResultError
from fgs.extract.borders import grazing
from fgs.extract.cloud import object_cloud
from fgs.extract.core import REASONS, FingertipSpace, extract_units
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.provenance import InputRef, Provenance
from fgs.rng import run_rng
from fgs.sensor.depth import is_depth_image


def smallest_radius(cfg: PipelineConfig, radius: float) -> float:
    """The radius the sampled cloud must serve: the smallest configured size (or ``radius``)."""
    return min([radius, *cfg.fingertips.values()])


def extract_config(cfg: PipelineConfig, label: str, radius: float,
                   viewpoint: np.ndarray | None = None) -> dict:
    """The configuration an extract artifact records (its freshness key for reruns)."""
    return {"extract": cfg.section("extract"), "fingertips": cfg.section("fingertips"),
            "fingertip": {"name": label, "radius": radius}, "closure": closure_config(cfg),
            "viewpoint": None if viewpoint is None else [float(v) for v in viewpoint]}


def closure_config(cfg: PipelineConfig) -> dict | None:
    """What the ridge fallback's force-closure test depends on (part of an extract artifact's
    freshness key), or None when ``extract.strip_ridge`` is not ``fallback``."""
    if cfg.extract.strip_ridge != "fallback":
        return None
    return {"friction": cfg.quality.friction, "cone_edges": cfg.quality.cone_edges,
            "min_contact_distance": cfg.plan.min_contact_distance, "q_min": cfg.plan.q_min}


def closure_test(cfg: PipelineConfig):
    """The ``closure`` argument of :func:`fgs.extract.core.extract_units` for ``cfg``: whether
    some unordered triple of units at least ``plan.min_contact_distance`` apart has Q > 0
    and Q ≥ ``plan.q_min`` (the final check's margin) with the ``quality`` section's cone
    (every triple of up to :data:`fgs.quality.core.ENUMERATE_CONTACTS` units, as the planner
    tests its spaces)."""
    from fgs.quality.core import ENUMERATE_CONTACTS, GraspQuality, first_closure, unordered_triples

    def closure(positions, normals, centroid, object_radius) -> bool:
        if len(positions) > ENUMERATE_CONTACTS:
            return True
        triples = unordered_triples(positions, cfg.plan.min_contact_distance)
        if not len(triples):
            return False
        quality = GraspQuality(positions, normals, centroid, object_radius,
                               cfg.quality.friction, cfg.quality.cone_edges)
        return first_closure(quality, triples, q_min=cfg.plan.q_min)[0]

    return closure


#: smaller radii tried, as fractions of the requested one, when no configured size has units
SHRINK = (0.8, 0.65, 0.5, 0.4)


def suggest_size(cfg: PipelineConfig, points: np.ndarray, normals: np.ndarray, radius: float,
                 scan_border: np.ndarray | None = None) -> str:
    """The largest smaller fingertip that finds units, as advice for the no-units error.

    The configured sizes below ``radius`` are tried first (largest first), then ``radius``
    shrunk by :data:`SHRINK`. Extraction does not fall back by itself: a smaller fingertip is
    another hand, so the user chooses it.
    """
    named = sorted(((r, k) for k, r in cfg.fingertips.items() if r < radius), reverse=True)
    tries = named + [(radius * f, f"{radius * f:.4g}") for f in SHRINK]
    for r, label in tries:
        space = extract_units(points, normals, r, cfg.extract, scan_border=scan_border,
                              rng=run_rng(cfg.seed, "extract.candidates"),
                              closure=closure_test(cfg))
        if space.n_units:
            return (f"--fingertip {label} (r = {r * 1e3:.3g} mm) finds {space.n_units} units")
    return (f"no fingertip down to r = {radius * SHRINK[-1] * 1e3:.3g} mm finds units "
            "(see the extract section of pipeline.yaml)")


def run_extract(
    cfg: PipelineConfig,
    object_spec: str,
    radius: float,
    label: str = "",
    viewpoint: np.ndarray | None = None,
    intrinsics: str | Path | None = None,
    extrinsics: str | Path | None = None,
) -> tuple[FingertipSpace, Provenance]:
    """Resolve, load and sample ``object_spec``, then extract units for a disc of ``radius`` m.

    viewpoint : (3,) m, object frame — the sensor position of a cloud: it orients estimated
    normals of a cloud that has none, and marks the cloud's grazing points as scan borders
    (:mod:`fgs.extract.borders`; ignored for meshes).
    intrinsics : a camera JSON; ``object_spec`` is then a depth image (.png mm / .npy m),
    ``extrinsics`` its optional cam2obj JSON (:mod:`fgs.sensor.depth`).

    Raises :class:`NoResultError` when no candidate becomes a unit (naming the reasons and the
    largest smaller fingertip that would find some).
    """
    scan_border = None
    inputs: list[InputRef] = []
    if intrinsics is not None:
        from fgs.extract.cloud import depth_cloud
        from fgs.sensor.depth import read_depth, read_extrinsics, read_intrinsics

        intr = read_intrinsics(intrinsics)
        depth = read_depth(object_spec)
        pose = read_extrinsics(extrinsics) if extrinsics is not None else None
        points, normals, scan_border = depth_cloud(depth, intr, pose, cfg.extract)
        normals_source = "depth-image"
        name = Path(object_spec).stem
        inputs = [InputRef.of("object", object_spec), InputRef.of("intrinsics", intrinsics)]
        if extrinsics is not None:
            inputs.append(InputRef.of("extrinsics", extrinsics))
        obj = {"name": name, "path": str(Path(object_spec).resolve()),
               "sha256": inputs[0].sha256, "scale": 1.0, "source": "depth-image"}
    else:
        if extrinsics is not None:
            raise InputError("--extrinsics needs --intrinsics (it places a depth image)")
        if is_depth_image(object_spec) and Path(object_spec).suffix.lower() == ".png":
            raise InputError(f"{object_spec}: a depth image needs --intrinsics camera.json")
        source = resolve_object(cfg, object_spec)
        geometry = load_object(source.path, source.scale)
        points, normals, normals_source = object_cloud(
            geometry, smallest_radius(cfg, radius), cfg.extract,
            run_rng(cfg.seed, "extract.sample"), viewpoint=viewpoint,
        )
        if viewpoint is not None and not geometry.is_mesh:
            scan_border = grazing(points, normals, np.asarray(viewpoint, float),
                                  cfg.extract.border_grazing_deg)
        name, obj = source.name, source.provenance()
        if not geometry.is_mesh:  # a scan of the object, not its file: realize takes --mesh
            obj["source"] = "cloud"
        inputs = [InputRef.of("object", source.path)]
    space = extract_units(points, normals, radius, cfg.extract, normals_source=normals_source,
                          rng=run_rng(cfg.seed, "extract.candidates"), scan_border=scan_border,
                          closure=closure_test(cfg))
    if space.n_units == 0:
        counts = space.reason_counts()
        why = ", ".join(f"{counts[k]} {k}" for k in REASONS[1:] if counts[k])
        raise NoResultError(
            f"no fingertip units found on {name} for r = {radius * 1e3:.4g} mm: "
            f"{len(space.candidates)} candidates from {len(points)} points, rejected as "
            f"{why or 'nothing'}; {suggest_size(cfg, points, normals, radius, scan_border)}"
        )
    provenance = Provenance(
        stage="extract",
        config=extract_config(cfg, label, radius, viewpoint),
        seed=cfg.seed,
        inputs=tuple(inputs),
        object=obj,
    )
    return space, provenance
