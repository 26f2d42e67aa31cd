"""The stage registry: each pipeline stage once, as data plus a run function.

A :class:`Stage` names the stage (the subcommand, the pipeline.yaml section, the artifact file),
its order in the pipeline, the kinds it reads and the kind it writes, and ``run``: inputs +
configuration -> an artifact written atomically (``fgs.artifacts.core.write_artifact``).
``fgs extract | hierarchy | reach | plan | realize`` are thin click wrappers around these run
functions, ``fgs batch`` schedules them as Dask tasks, ``fgs eval`` uses the same in-memory
wiring (:func:`resolve_hand`, :func:`build_reach`, :func:`plan_search`, :func:`plan_check`) and
``fgs inspect`` names the stage that wrote a kind and the stages it feeds.

Run functions take ``bar``: a factory ``bar(total, label)`` returning a context manager whose
value has ``update(k)`` (``click.progressbar`` fits); the default draws nothing, as library code
never prints.

:func:`is_fresh` is the skip rule for reruns: an output is fresh when it is an artifact of the
stage's kind whose inputs are unchanged (sha256), whose recorded inputs are the given ones, and
whose provenance records the same configuration sections (and seed) a run would record now.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fgs.artifacts.core import InputRef, Provenance, open_artifact
from fgs.config import PipelineConfig, replace_section
from fgs.errors import FgsError, InputError

log = logging.getLogger(__name__)

Bar = Callable[[int, str], Any]


class _NoBar:
    def update(self, k: int) -> None:
        pass


@contextlib.contextmanager
def no_bar(total: int, label: str) -> Iterator[_NoBar]:
    yield _NoBar()


@dataclass(frozen=True)
class Ran:
    """What a run function returns: the record, its provenance, the artifact path and the
    side products a caller may want (``info``: e.g. the cloud for a recording)."""

    record: Any
    provenance: Provenance
    path: Path
    info: dict[str, Any] = field(default_factory=dict)


# --- the in-memory wiring shared by the commands, fgs batch and fgs eval -------------------
def resolve_hand(cfg: PipelineConfig, hand: str | None = None):
    """``(HandModel, yaml path)`` of ``hand`` or ``reach.hand``; a .yaml path in pipeline.yaml is
    relative to that file, one given on the command line to the working directory."""
    from fgs.hand.model import hand_path, load_hand

    spec = hand or cfg.reach.hand
    if hand is None and Path(spec).suffix in (".yaml", ".yml"):
        spec = str(cfg.resolve(spec))
    path = hand_path(spec)
    return load_hand(path), path


def reach_provenance(cfg: PipelineConfig, hand_file: Path) -> Provenance:
    return Provenance(stage="reach", config=stage_config("reach", cfg), seed=cfg.seed,
                      inputs=(InputRef.of("hand", hand_file),))


def build_reach(cfg: PipelineConfig, model, hand_file: Path,
                progress: Callable[[int], None] | None = None):
    """``(ReachSet, Provenance)``: the reach set of ``model`` with ``cfg.reach``, run 0's seed."""
    from fgs.reach.core import build_reach_set
    from fgs.rng import run_rng

    reach_set = build_reach_set(model, cfg.reach, run_rng(cfg.seed, "reach", 0), progress=progress)
    return reach_set, reach_provenance(cfg, hand_file)


def hand_of_reach(reach_set, r_prov: Provenance, reach_path: Path):
    """The hand a reach set was sampled for: its recorded yaml, else its name."""
    from fgs.hand import load_hand

    ref = r_prov.input("hand")
    spec = ref.path if ref is not None and Path(ref.path).is_file() else reach_set.hand
    try:
        return load_hand(spec)
    except FileNotFoundError:
        raise InputError(f"{reach_path}: its hand {spec!r} cannot be found") from None


def plan_search(cfg: PipelineConfig, tree, index, points=None, scan: bool = False, check=None):
    """The planner's search space over a hierarchy, for a ``ReachIndex``; ``points`` (n, 3) the
    object's cloud (for ``plan.access``); ``scan``: the cloud is a depth scan; ``check``: the
    plan's final check (its seeds' deep flag enters Θ)."""
    from fgs.plan.core import make_space

    return make_space(tree, index, cfg.plan, cfg.quality, points, scan=scan, check=check)


def plan_space(cfg: PipelineConfig, tree, index, check, points=None, scan: bool = False):
    """``(SearchSpace, searched)``: :func:`plan_search` over ``tree``, or over its widened
    hierarchy (the units and the reserve) when no grasp of the units passes ``check``
    (:func:`fgs.plan.reserve.choose_space`)."""
    from fgs.plan.reserve import choose_space

    return choose_space(tree, lambda t: plan_search(cfg, t, index, points, scan=scan,
                                                    check=check), check)


def plan_check(cfg: PipelineConfig, reach_set, hand, points, normals=None, index=None,
               unseen=None, one_sided: bool | None = None):
    """The planner's final check (the kinematic fit, collision and touch) on the object cloud
    ``points`` (n, 3) with its outward ``normals`` (n, 3) (None: no touch check); ``unseen``:
    the scan's :class:`fgs.plan.unseen.UnseenSpace` (None for a complete cloud); ``one_sided``:
    the cloud is one view's (None: when ``unseen`` has one view)."""
    from fgs.plan.checks import FinalCheck

    return FinalCheck.from_config(reach_set, hand, points, cfg.plan, cfg.quality, index=index,
                                  normals=normals, unseen=unseen, one_sided=one_sided)


# --- the configuration sections each stage records ----------------------------------------
def stage_config(name: str, cfg: PipelineConfig, **options: Any) -> dict[str, Any]:
    """The ``config`` provenance attribute stage ``name`` writes under ``cfg``."""
    if name == "extract":
        from fgs.extract.pipeline import extract_config

        label, radius = cfg.fingertip_radius(options.get("fingertip"))
        return extract_config(cfg, label, radius, options.get("viewpoint"))
    sections = get(name).sections
    if name == "realize" and options.get("hold"):
        sections += ("hold",)  # fgs realize --hold also records the hold test's section
    return {s: cfg.section(s) for s in sections}


# --- run functions: inputs + config -> artifact --------------------------------------------
def run_extract(cfg: PipelineConfig, object_spec: str, output: Path, fingertip: str | None = None,
                viewpoint: list[float] | None = None, bar: Bar = no_bar,
                intrinsics: str | Path | None = None, extrinsics: str | Path | None = None) -> Ran:
    from fgs.artifacts import fingertips as artifact
    from fgs.extract.pipeline import run_extract as extract

    label, radius = cfg.fingertip_radius(fingertip)
    space, prov = extract(cfg, object_spec, radius, label, viewpoint=viewpoint,
                          intrinsics=intrinsics, extrinsics=extrinsics)
    path = artifact.write(output, space, prov, fingertip=label)
    return Ran(space, prov, path, {"label": label, "radius": radius})


def run_hierarchy(cfg: PipelineConfig, fingertips_path: Path, output: Path, bar: Bar = no_bar) -> Ran:
    from fgs.artifacts import fingertips
    from fgs.artifacts import hierarchy as artifact
    from fgs.hierarchy.core import build_hierarchy

    space, ft_prov = fingertips.read(fingertips_path)
    tree = build_hierarchy(space.unit_positions, space.unit_normals, space.centroid,
                           space.object_radius, cfg.hierarchy,
                           reserve=(space.reserve_positions, space.reserve_normals))
    label = fingertips.fingertip_name(fingertips_path)
    prov = Provenance(stage="hierarchy", config=stage_config("hierarchy", cfg), seed=-1,
                      inputs=(InputRef.of("fingertips", fingertips_path),),
                      object=dict(ft_prov.object))
    path = artifact.write(output, tree, prov, (space.points, space.normals), space.radius, label)
    return Ran(tree, prov, path, {"space": space, "fingertips_provenance": ft_prov})


def run_reach(cfg: PipelineConfig, output: Path, hand: str | None = None, samples: int | None = None,
              bar: Bar = no_bar) -> Ran:
    from fgs.artifacts import reach as artifact

    cfg = replace_section(cfg, "reach", hand=hand, samples=samples)
    model, hand_file = resolve_hand(cfg, hand)
    with bar(cfg.reach.samples, f"reach {model.name}") as b:
        reach_set, prov = build_reach(cfg, model, hand_file, progress=b.update)
    path = artifact.write(output, reach_set, prov)
    return Ran(reach_set, prov, path, {"hand": model})


def depth_view_unseen(h_prov: Provenance, margin: float):
    """The :class:`fgs.plan.unseen.UnseenSpace` of the depth image a hierarchy was built from
    (through its fingertips file's recorded inputs: the image, the intrinsics and the optional
    extrinsics), or None with a logged note when those files are gone."""
    import numpy as np

    from fgs.artifacts import fingertips
    from fgs.plan.unseen import UnseenSpace
    from fgs.sensor.depth import read_depth, read_extrinsics, read_intrinsics

    ref = h_prov.input("fingertips")
    try:
        if ref is None:
            raise FileNotFoundError("the hierarchy records no fingertips file")
        with open_artifact(ref.path, fingertips.KIND, (fingertips.SCHEMA_VERSION,)) as (_, ft_prov):
            pass  # the provenance is all this needs, not the cloud and units
        image, intr_ref = ft_prov.input("object"), ft_prov.input("intrinsics")
        if image is None or intr_ref is None:
            raise FileNotFoundError("its fingertips file records no depth image")
        depth = read_depth(image.path)
        intr = read_intrinsics(intr_ref.path)
        pose_ref = ft_prov.input("extrinsics")
        cam2obj = read_extrinsics(pose_ref.path) if pose_ref is not None else np.eye(4)
    except (FileNotFoundError, FgsError) as exc:
        log.warning("no unseen-space test for this depth image: %s", exc)
        return None
    return UnseenSpace(depth[None], np.linalg.inv(cam2obj)[None], intr.fx, intr.fy, intr.cx,
                       intr.cy, float(margin))


def run_plan(cfg: PipelineConfig, hierarchy: Path, reach: Path, output: Path,
             runs: int | None = None, method: str | None = None, bar: Bar = no_bar) -> Ran:
    from fgs.artifacts import hierarchy as hierarchy_art
    from fgs.artifacts import plans as artifact
    from fgs.artifacts import reach as reach_art
    from fgs.plan.core import plan
    from fgs.reach.query import ReachIndex

    cfg = replace_section(cfg, "plan", runs=runs, method=method)
    pc = cfg.plan
    tree, h_prov = hierarchy_art.read(hierarchy)
    points, normals = hierarchy_art.read_cloud(hierarchy)
    reach_set, r_prov = reach_art.read(reach)
    hand = hand_of_reach(reach_set, r_prov, reach)
    index = ReachIndex(reach_set)
    # a depth image is one view: a scan, one-sided, and the space behind it unseen
    one_sided = h_prov.object.get("source") == "depth-image"
    unseen = depth_view_unseen(h_prov, cfg.plan.unseen_margin) if one_sided else None
    check = plan_check(cfg, reach_set, hand, points, normals, index, unseen=unseen,
                       one_sided=one_sided)
    space, searched = plan_space(cfg, tree, index, check, points, scan=one_sided)
    with bar(pc.runs, f"plan {pc.method}") as b:
        result = plan(space, check, pc, cfg.seed, progress=b.update)
    result = dataclasses.replace(result, searched=searched)
    prov = Provenance(stage="plan", config=stage_config("plan", cfg), seed=cfg.seed,
                      inputs=(InputRef.of("hierarchy", hierarchy), InputRef.of("reach", reach)),
                      object=dict(h_prov.object))
    path = artifact.write(output, result, prov)
    return Ran(result, prov, path, {"points": points})


def run_realize(cfg: PipelineConfig, plans: Path, output: Path, object_spec: str | None = None,
                mesh: Path | None = None, hand: str | None = None, runs: int | None = None,
                bar: Bar = no_bar, hold: bool = False) -> Ran:
    """``hold``: also run the dynamic hold test on every stable grasp (the ``hold`` section);
    its results go into the same grasps.h5 (optional ``hold/`` group)."""
    from fgs.artifacts import grasps as artifact
    from fgs.realize.pipeline import prepare_realize, with_holds
    from fgs.realize.pipeline import run_realize as realize

    job = prepare_realize(cfg, plans, object_spec, mesh, hand)
    n = len(job.plan_result.runs) if runs is None else min(runs, len(job.plan_result.runs))
    with bar(n, "realize") as b:
        done = [0]

        def progress(k: int) -> None:
            b.update(k - done[0])
            done[0] = k

        grasps, prov = realize(cfg, job, runs, progress)
    if hold:
        grasps, prov = with_holds(cfg, job, grasps, prov)
    path = artifact.write(output, grasps, prov)
    return Ran(grasps, prov, path, {"job": job})


# --- the table ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Stage:
    """One pipeline stage. ``inputs``: kinds read (``object`` and ``hand`` are source files);
    ``output``: the artifact kind written, as ``filename``; ``sections``: the pipeline.yaml
    sections its provenance records; ``seeded``: whether its provenance records ``cfg.seed``."""

    name: str
    order: int
    inputs: tuple[str, ...]
    output: str
    filename: str
    sections: tuple[str, ...]
    seeded: bool
    run: Callable[..., Ran]


STAGES: tuple[Stage, ...] = (
    Stage("extract", 1, ("object",), "fingertips", "fingertips.h5",
          ("extract", "fingertips"), True, run_extract),
    Stage("hierarchy", 2, ("fingertips",), "hierarchy", "hierarchy.h5", ("hierarchy",), False,
          run_hierarchy),
    Stage("reach", 3, ("hand",), "reach", "reach.h5", ("reach",), True, run_reach),
    Stage("plan", 4, ("hierarchy", "reach"), "plans", "plans.h5", ("plan", "quality"), True,
          run_plan),
    Stage("realize", 5, ("plans", "object", "hand"), "grasps", "grasps.h5",
          ("realize", "quality"), False, run_realize),
)


def get(name: str) -> Stage:
    for s in STAGES:
        if s.name == name:
            return s
    raise KeyError(name)


def producer(kind: str) -> Stage | None:
    """The stage that writes artifacts of ``kind`` (None for kinds no stage writes)."""
    return next((s for s in STAGES if s.output == kind), None)


def consumers(kind: str) -> list[Stage]:
    """The stages that read artifacts of ``kind``, in pipeline order."""
    return [s for s in STAGES if kind in s.inputs]


def is_fresh(name: str, cfg: PipelineConfig, output: Path, inputs: dict[str, Path],
             **options: Any) -> bool:
    """Whether ``output`` is what running stage ``name`` on ``inputs`` (role -> path) would
    give now; see the module docstring. Anything unreadable counts as not fresh."""
    import importlib

    from fgs.artifacts import KIND_MODULES

    stage = get(name)
    if not Path(output).is_file():
        return False
    module = importlib.import_module(KIND_MODULES[stage.output])
    try:
        with open_artifact(output, stage.output, (module.SCHEMA_VERSION,)) as (_, prov):
            pass
    except (FgsError, OSError, ValueError, KeyError) as exc:
        log.info("%s is not fresh: %s", output, exc)
        return False
    want = json.loads(json.dumps(stage_config(name, cfg, **options), sort_keys=True))
    if dict(prov.config) != want or (stage.seeded and prov.seed != cfg.seed):
        log.info("%s is not fresh: written with another configuration", output)
        return False
    for ref in prov.inputs:
        if not Path(ref.path).is_file():
            log.info("%s is not fresh: its input %s is gone", output, ref.path)
            return False
    for role, path in inputs.items():
        ref = prov.input(role)
        if ref is None or ref.path != str(Path(path).resolve()):
            log.info("%s is not fresh: it was made from another %s", output, role)
            return False
    return True


__all__ = ["STAGES", "Stage", "Ran", "get", "producer", "consumers", "is_fresh", "stage_config",
           "resolve_hand", "build_reach", "hand_of_reach", "plan_search", "plan_space", "plan_check",
           "run_extract", "run_hierarchy", "run_reach", "run_plan", "run_realize"]
