"""``fgs realize`` without the CLI: plans.h5 + the true mesh -> a :class:`GraspSet`.

Finds the object (the plan's provenance ``object`` dict unless given), refuses a mesh whose
sha256 differs from the planned object's, reads the plans' reach set for the samples' finger
contact points (:func:`plan_reach`), writes the hand's URDF to a temporary directory, and
realizes every run's rounds in order (:func:`fgs.realize.core.realize_run`).
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fgs.artifacts.core import InputRef, Provenance, file_sha256
from fgs.config import PipelineConfig
from fgs.errors import ArtifactError, InputError
from fgs.objects.catalogue import ObjectSource, resolve_object
from fgs.objects.load import ObjectGeometry, load_object
from fgs.realize.core import hypotheses_of, realize_run
from fgs.realize.handspec import from_hand_model
from fgs.realize.surface import SurfaceNormals, mass_properties, quality_function

log = logging.getLogger(__name__)


#: provenance ``object.source`` values of a planned object that is a scan of the real one
SCANS = ("depth-image", "cloud")


def resolve_mesh(cfg: PipelineConfig, planned: dict, object_spec: str | None,
                 mesh: Path | None) -> ObjectSource:
    """The object to realize on; one-line error when it is not the planned object's file."""
    if object_spec is not None and mesh is not None:
        raise InputError("give either --object or --mesh, not both")
    if mesh is not None:
        if not Path(mesh).is_file():
            raise InputError(f"mesh {mesh} does not exist (expected the object's mesh file)")
        src = ObjectSource(Path(mesh).stem, Path(mesh).resolve(), float(planned.get("scale", 1.0)))
    elif object_spec is not None:
        src = resolve_object(cfg, object_spec)
    else:
        path = planned.get("path")
        if not path:
            raise InputError("the plans do not name their object; pass --object NAME or --mesh FILE")
        if not Path(path).is_file():
            raise InputError(f"the planned object's file {path} is missing; pass --mesh FILE")
        src = ObjectSource(str(planned.get("name", Path(path).stem)), Path(path),
                           float(planned.get("scale", 1.0)))
    want = planned.get("sha256")
    # A depth image or a point cloud is a scan of the object, not its file: the mesh given is
    # the truth.
    if want and not (mesh is not None and planned.get("source") in SCANS):
        got = file_sha256(src.path)
        if got != want:
            raise InputError(
                f"mesh {src.path} (sha256 {got[:12]}) is not the planned object "
                f"{planned.get('name', '?')} (sha256 {want[:12]}); realize on the mesh that was planned"
            )
    return src


def load_mesh(src: ObjectSource) -> ObjectGeometry:
    geom = load_object(src.path, src.scale)
    if not geom.is_mesh:
        raise InputError(
            f"{src.path} is a point cloud; realization needs the object's triangle mesh (--mesh FILE)"
        )
    return geom


def centre_of_mass(plans_prov: Provenance, geom: ObjectGeometry) -> tuple[np.ndarray, float]:
    """(c (3,), λ) as the planner used them: the hierarchy's cloud centroid and object radius
    when its artifact is still there, else the mesh's surface centroid and radius."""
    ref = plans_prov.input("hierarchy")
    if ref is not None and Path(ref.path).is_file():
        try:
            from fgs.artifacts import hierarchy as hier_art

            h, _ = hier_art.read(ref.path, check_fresh=False)
            return np.asarray(h.centroid, float), float(h.object_radius)
        except (ArtifactError, InputError, ImportError, AttributeError) as exc:
            log.warning("cannot read the plan's hierarchy %s (%s); using the mesh", ref.path, exc)
    return mass_properties(geom.vertices, geom.faces)


#: GraspSet.contact_model values: where on each finger the descent puts the synthesized contact
CONTACT_MODELS = ("sampled", "touch", "touch (reach set missing)", "touch (no sampled points)")


def plan_reach(plan_prov: Provenance) -> tuple[Any, Path | None, str]:
    """The reach set the plans were made with: ``(ReachSet or None, path, contact_model)``.

    ``sampled`` when it stores the samples' finger contact points (``local_points``), else
    ``touch (no sampled points)``. A stale reach set (its hand file changed) is refused with one
    line; a reach file that is gone falls back to ``touch`` with a warning, and the artifact
    says so.
    """
    ref = plan_prov.input("reach")
    if ref is None:
        log.warning("the plans do not name their reach set; realizing without sampled points")
        return None, None, CONTACT_MODELS[2]
    path = Path(ref.path)
    if not path.is_file():
        log.warning("the plans' reach set %s is gone; realizing without the sampled contact "
                    "points", path)
        return None, path, CONTACT_MODELS[2]
    from fgs.artifacts import reach as reach_art

    reach, _ = reach_art.read(path)
    if reach.local_points is None or reach.local_normals is None:
        return reach, path, CONTACT_MODELS[3]
    return reach, path, CONTACT_MODELS[0]


@dataclass(frozen=True)
class RealizeJob:
    """Everything ``fgs realize`` needs, validated before any work starts."""

    plans_path: Path
    plan_result: Any
    plan_prov: Provenance
    source: ObjectSource
    geometry: ObjectGeometry
    hand: Any
    hand_file: Path
    centroid: np.ndarray
    torque_scale: float
    #: the plans' reach set (None when missing) and its path; contact_model in CONTACT_MODELS
    reach: Any = None
    reach_path: Path | None = None
    contact_model: str = CONTACT_MODELS[1]


def prepare_realize(cfg: PipelineConfig, plans_path: Path, object_spec: str | None = None,
                    mesh: Path | None = None, hand_name: str | None = None) -> RealizeJob:
    """Read the plans, find and check the mesh, load the hand: every one-line error up front."""
    from fgs.artifacts import plans as plans_art
    from fgs.hand import load_hand
    from fgs.hand.model import hand_path

    plan_result, plan_prov = plans_art.read(plans_path)
    src = resolve_mesh(cfg, dict(plan_prov.object), object_spec, mesh)
    geom = load_mesh(src)
    spec = hand_name or cfg.reach.hand
    hand = load_hand(spec)
    centroid, lam = centre_of_mass(plan_prov, geom)
    reach, reach_path, model = (plan_reach(plan_prov) if cfg.realize.contact_point == "sampled"
                                else (None, None, CONTACT_MODELS[1]))
    return RealizeJob(Path(plans_path), plan_result, plan_prov, src, geom, hand, hand_path(spec),
                      centroid, lam, reach, reach_path, model)


def run_realize(cfg: PipelineConfig, job: RealizeJob, runs: int | None = None,
                progress: Callable[[int], None] | None = None):
    """Realize the job's plan runs (the first ``runs``); returns ``(GraspSet, Provenance)``."""
    from fgs.artifacts.grasps import GraspSet
    from fgs.hand.urdf import write_urdf
    from fgs.realize.sim import Simulator

    hand, geom = job.hand, job.geometry
    spec = from_hand_model(hand)
    quality = quality_function(job.centroid, job.torque_scale, cfg.quality.friction,
                               cfg.quality.cone_edges)
    normals = SurfaceNormals(geom.vertices, geom.faces)
    plan_runs = list(job.plan_result.runs)[: runs if runs is not None else None]
    results = []
    with tempfile.TemporaryDirectory(prefix="fgs-realize-") as tmp:
        urdf = write_urdf(hand, Path(tmp) / f"{hand.name}.urdf")
        with Simulator(urdf, hand.joint_names, geom.vertices, geom.faces) as sim:
            for k, run in enumerate(plan_runs):
                hyps, total, plan_time = hypotheses_of(run, job.reach)
                results.append(realize_run(sim, spec, hyps, cfg.realize, quality, normals,
                                           rounds_total=total, plan_time_total=plan_time))
                if progress is not None:
                    progress(k + 1)
    grasps = GraspSet(tuple(results), hand.name, tuple(hand.link_names), job.centroid,
                      job.torque_scale, job.contact_model)
    prov = Provenance(
        stage="realize",
        config={"realize": cfg.section("realize"), "quality": cfg.section("quality")},
        seed=-1,
        inputs=(InputRef.of("plans", job.plans_path), InputRef.of("mesh", job.source.path),
                InputRef.of("hand", job.hand_file))
        + ((InputRef.of("reach", job.reach_path),) if job.reach is not None else ()),
        object=job.source.provenance(),
    )
    return grasps, prov


def hold_friction(cfg: PipelineConfig) -> float:
    """μ of the hold test: ``hold.friction``, or the planner's ``quality.friction`` when 0."""
    return float(cfg.hold.friction or cfg.quality.friction)


def convex_cache(cfg: PipelineConfig) -> Path:
    """Where convex decompositions are cached (per mesh sha256)."""
    return cfg.resolve("artifacts") / "cache" / "convex"


def with_holds(cfg: PipelineConfig, job: RealizeJob, grasps: Any, prov: Provenance):
    """``(GraspSet, Provenance)`` with the hold test of every stable run attached (the
    artifact's ``hold/`` group) and the ``hold`` section recorded in the provenance."""
    import dataclasses

    holds = run_holds(cfg, job.hand, job.geometry, grasps)
    grasps = dataclasses.replace(grasps, holds=tuple(holds), hold_config={
        **cfg.hold.to_dict(), "friction": hold_friction(cfg)})
    prov = dataclasses.replace(prov, config={**prov.config, "hold": cfg.section("hold")})
    return grasps, prov


def run_holds(cfg: PipelineConfig, hand: Any, geometry: ObjectGeometry, grasps: Any,
              control: str = "grasp", which: str = "stable") -> list:
    """Hold-test the chosen grasp of every stable run of ``grasps`` (a GraspSet), or with
    ``which="realized"`` of every run realized with only the pads touching, stable or not."""
    from fgs.hand.urdf import write_urdf
    from fgs.realize.holdsim import hold_tests

    if which not in ("stable", "realized"):
        raise ValueError(f"unknown selection {which!r} (stable, realized)")
    todo = [(i, r.final.palm2obj, r.final.joints) for i, r in enumerate(grasps.runs)
            if (r.stable if which == "stable" else r.final is not None and r.final.ok)]
    if not todo:
        return []
    with tempfile.TemporaryDirectory(prefix="fgs-hold-") as tmp:
        urdf = write_urdf(hand, Path(tmp) / f"{hand.name}.urdf")
        return hold_tests(urdf, hand, geometry.vertices, geometry.faces, grasps.centroid, todo,
                          cfg.hold, hold_friction(cfg), convex_cache(cfg), control)
