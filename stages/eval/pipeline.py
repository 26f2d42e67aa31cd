"""The pipeline ``fgs eval`` runs: the stage cores called in-process, upstream artifacts reused.

:class:`EvalPipeline` implements the :class:`fgs.eval.experiments.Pipeline` protocol:

- ``space(object, size, source)``: the object's cloud — sampled from the mesh (``mesh``), or a
  virtual-sensor scan (``noisy``: the multi-view circle; ``partial``: one view;
  ``partial:k/N``: the first k of N partial viewpoints) — its fingertip units
  (``fgs.extract``, with the scan's borders) and hierarchy (``fgs.hierarchy``). For ``mesh`` a fresh
  ``artifacts/<object>/<size>/fingertips.h5`` written with the same extract configuration is
  reused instead of extracting again.
- ``runs(space, n, method, ...)``: ``fgs.plan`` runs 0..n−1 (groups of ``plan.lockstep`` in
  lockstep, as ``fgs plan`` plans them) and ``fgs.realize`` of each run's passing hypothesis
  on the **true mesh**.
  Results are memoised per (space, method), so experiments run in one process share them.

The reach set is the expensive upstream artifact: ``artifacts/hands/<hand>/reach.h5`` (or
``DIR/cache/reach.h5``) is reused when written with the current reach configuration; otherwise it
is built once and written to ``DIR/cache/reach.h5``.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np

from fgs.artifacts.core import InputRef, Provenance
from fgs.config import PipelineConfig
from fgs.errors import FgsError, InputError, NoResultError
from fgs.eval.outcome import RunOutcome, Space
from fgs.eval.scanning import scan_object
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.rng import run_rng

log = logging.getLogger(__name__)

SECTIONS = ("fingertips", "extract", "hierarchy", "reach", "quality", "plan", "realize",
            "sensor", "eval")


class EvalPipeline:
    """The stage cores for ``fgs eval``, with caching. ``close()`` releases the simulators."""

    def __init__(self, cfg: PipelineConfig, out_dir: Path) -> None:
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        self.cache_dir = self.out_dir / "cache"
        self.artifacts_dir = cfg.resolve("artifacts")
        self._objects: dict[str, Any] = {}
        self._spaces: dict[tuple, Space] = {}
        self._plans: dict[tuple, dict[int, Any]] = {}
        self._real: dict[tuple, dict[int, Any]] = {}
        self._sims: dict[str, Any] = {}
        self._normals: dict[str, Any] = {}
        self._hand = None
        self._hand_file: Path | None = None
        self._reach = None
        self._inputs: dict[str, InputRef] = {}
        self._parent: EvalPipeline | None = None

    def variant(self, **sections: dict[str, Any]) -> EvalPipeline:
        """This pipeline with some config values replaced (``plan={"final_check": "code"}``):
        it shares the objects and, while extract and hierarchy are unchanged, the fingertip
        spaces; its own reach set, plans and simulators (caches under ``DIR/cache/variant-*``)."""
        from fgs.config import replace_section

        cfg = self.cfg
        for name, changes in sections.items():
            cfg = replace_section(cfg, name, **changes)
        if cfg == self.cfg:
            return self
        tag = "-".join(f"{k}={v}" for n in sorted(sections) for k, v in sorted(sections[n].items()))
        out = EvalPipeline(cfg, self.out_dir)
        out.cache_dir = self.cache_dir / f"variant-{tag}"
        out._objects = self._objects
        from fgs.extract.pipeline import closure_config

        if all(cfg.section(s) == self.cfg.section(s) for s in ("fingertips", "extract",
                                                                "hierarchy")) \
                and closure_config(cfg) == closure_config(self.cfg):
            out._parent = self
        return out

    # --- provenance -----------------------------------------------------------------------
    def provenance(self, experiment: str) -> Provenance:
        return Provenance(
            stage="eval",
            config={"experiment": experiment,
                    **{s: self.cfg.section(s) for s in SECTIONS}},
            seed=self.cfg.seed,
            inputs=tuple(self._inputs.values()),
        )

    # --- objects and spaces ---------------------------------------------------------------
    def _object(self, name: str):
        if name not in self._objects:
            src = resolve_object(self.cfg, name)
            geom = load_object(src.path, src.scale)
            if not geom.is_mesh:
                raise InputError(f"{src.path}: fgs eval needs the true mesh of {name} to execute "
                                 "grasps on (got a point cloud)")
            self._inputs[f"object:{name}"] = InputRef.of(f"object:{name}", src.path)
            self._objects[name] = (src, geom)
        return self._objects[name]

    def _cached_fingertips(self, name: str, size: str, radius: float):
        if not self.cfg.eval.cache:
            return None
        from fgs.artifacts import fingertips as artifact

        src, _ = self._object(name)
        path = self.artifacts_dir / name / size / "fingertips.h5"
        if not path.is_file():
            return None
        try:
            space, prov = artifact.read(path)
        except FgsError as exc:
            log.info("not reusing %s: %s", path, exc)
            return None
        from fgs.extract.pipeline import closure_config

        # the seed draws the cloud and the candidates: another seed's units are other units
        same = (prov.seed == self.cfg.seed
                and prov.config.get("extract") == self.cfg.section("extract")
                and prov.config.get("closure") == closure_config(self.cfg)
                and abs(space.radius - radius) < 1e-12
                and prov.object.get("sha256") == src.provenance()["sha256"])
        if same:
            log.info("reusing %s", path)
            self._inputs[f"fingertips:{name}/{size}"] = InputRef.of("fingertips", path)
        return space if same else None

    def _fingertips(self, name: str, size: str, radius: float, source: str):
        from fgs.extract.borders import scan_border
        from fgs.extract.core import REASONS, extract_units
        from fgs.extract.pipeline import closure_test

        if source == "mesh":
            space = self._cached_fingertips(name, size, radius)
            if space is None:
                from fgs.extract.pipeline import run_extract

                space, _ = run_extract(self.cfg, name, radius, size)
            return space, np.zeros((0, 3)), None
        views, of = partial_views(source)
        record, _ = scan_object(self.cfg, name, partial=source.startswith("partial"),
                                views=views, of=of)
        space = extract_units(record.points, record.normals, radius, self.cfg.extract,
                              normals_source="pca-towards-camera",
                              rng=run_rng(self.cfg.seed, "extract.candidates"),
                              scan_border=scan_border(record.points, record.normals,
                                                      record.eyes(), record.depth_jump,
                                                      self.cfg.extract),
                              closure=closure_test(self.cfg))
        if space.n_units == 0:
            counts = space.reason_counts()
            raise NoResultError(
                f"no fingertip units on the {source} scan of {name} for {size}: "
                + ", ".join(f"{counts[k]} {k}" for k in REASONS[1:] if counts[k]))
        return space, record.surface_points, record

    def space(self, name: str, size: str, source: str = "mesh") -> Space:
        key = (name, size, source)
        if key in self._spaces:
            return self._spaces[key]
        if self._parent is not None:
            sp = self._parent.space(name, size, source)
            keep = {k: sp.handles[k] for k in ("fingertips", "hierarchy", "scan")
                    if k in sp.handles}
            self._spaces[key] = dataclasses.replace(sp, handles=keep)
            return self._spaces[key]
        from fgs.hierarchy.core import build_hierarchy

        label, radius = self.cfg.fingertip_radius(size)
        _, geom = self._object(name)
        fs, observed, record = self._fingertips(name, size, radius, source)
        hier = build_hierarchy(fs.unit_positions, fs.unit_normals, fs.centroid, fs.object_radius,
                               self.cfg.hierarchy,
                               reserve=(fs.reserve_positions, fs.reserve_normals))
        sp = Space(name=name, size=size, radius=radius, source=source, vertices=geom.vertices,
                   faces=geom.faces, points=fs.points, normals=fs.normals, units=fs.n_units,
                   centroid=fs.centroid, object_radius=fs.object_radius, observed=observed,
                   handles={"fingertips": fs, "hierarchy": hier})
        if record is not None:  # the views the scan was taken from: check (c)'s unseen space
            sp.handles["scan"] = record
        log.info("%s/%s/%s: %d points, %d units", name, size, source, len(fs.points), fs.n_units)
        self._spaces[key] = sp
        return sp

    # --- hand and reach -------------------------------------------------------------------
    def hand(self):
        if self._hand is None:
            from fgs.registry import resolve_hand

            self._hand, self._hand_file = resolve_hand(self.cfg)
        return self._hand

    def reach(self):
        """(ReachSet, ReachIndex), reused from a fresh artifact or built and cached."""
        if self._reach is not None:
            return self._reach
        from fgs.reach.query import ReachIndex

        reach_set = self._cached_reach()
        if reach_set is None:
            reach_set = self._build_reach()
        self._reach = (reach_set, ReachIndex(reach_set))
        return self._reach

    def _reach_candidates(self) -> list[Path]:
        hand = Path(self.cfg.reach.hand).stem
        return [self.artifacts_dir / "hands" / hand / "reach.h5", self.cache_dir / "reach.h5"]

    def _cached_reach(self):
        if not self.cfg.eval.cache:
            return None
        from fgs.artifacts import reach as artifact

        for path in self._reach_candidates():
            if not path.is_file():
                continue
            try:
                reach_set, prov = artifact.read(path)
            except FgsError as exc:
                log.info("not reusing %s: %s", path, exc)
                continue
            if prov.config.get("reach") == self.cfg.section("reach") and prov.seed == self.cfg.seed:
                log.info("reusing %s", path)
                self._inputs["reach"] = InputRef.of("reach", path)
                return reach_set
            log.info("not reusing %s: written with another reach configuration", path)
        return None

    def _build_reach(self):
        from fgs.registry import build_reach

        # The registry's recipe, as `fgs reach`, so the cached file equals the CLI's artifact.
        log.info("building the reach set (%d samples)", self.cfg.reach.samples)
        reach_set, prov = build_reach(self.cfg, self.hand(), self._hand_file)
        if self.cfg.eval.cache:
            from fgs.artifacts import reach as artifact

            path = artifact.write(self.cache_dir / "reach.h5", reach_set, prov)
            self._inputs["reach"] = InputRef.of("reach", path)
        return reach_set

    # --- planning and realization ---------------------------------------------------------
    def _plan(self, sp: Space, method: str, run_ids: list[int]) -> list:
        from fgs.plan.core import plan
        from fgs.registry import plan_check, plan_space

        reach_set, index = self.reach()
        check = sp.handles.get("check")
        if check is None:
            unseen = None
            if "scan" in sp.handles:
                from fgs.plan.unseen import UnseenSpace

                unseen = UnseenSpace.from_scan(sp.handles["scan"], self.cfg.plan.unseen_margin)
            check = plan_check(self.cfg, reach_set, self.hand(), sp.points, sp.normals, index,
                               unseen=unseen)
            sp.handles["check"] = check
        search = sp.handles.get("search")
        if search is None:
            # the units, or with their reserve when no grasp of them passes (fgs.plan.reserve)
            search, _ = plan_space(
                self.cfg, sp.handles["hierarchy"], index, check, sp.points,
                scan="scan" in sp.handles)
            sp.handles["search"] = search
        plan_cfg = self.cfg.plan
        if sp.source.startswith("partial"):
            # on a partial view the robot moves after eval.partial_rounds (docs/eval.md)
            plan_cfg = dataclasses.replace(plan_cfg, max_rounds=self.cfg.eval.partial_rounds)
        return list(plan(search, check, plan_cfg, self.cfg.seed, runs=run_ids,
                         method=method).runs)

    def _world(self, name: str):
        if name not in self._sims:
            from fgs.hand.urdf import write_urdf
            from fgs.realize.sim import Simulator
            from fgs.realize.surface import SurfaceNormals

            _, geom = self._object(name)
            urdf = write_urdf(self.hand(), self.cache_dir / "hands" / f"{self.hand().name}.urdf")
            self._sims[name] = Simulator(urdf, self.hand().joint_names, geom.vertices, geom.faces)
            self._normals[name] = SurfaceNormals(geom.vertices, geom.faces)
        return self._sims[name], self._normals[name]

    def _realize(self, sp: Space, run) -> Any:
        """Execute the run's passing hypothesis on the true mesh, as ``fgs realize`` does.

        Q uses the planner's centre of mass and radius for a mesh cloud (as ``fgs realize``);
        for a scan, the true mesh's surface centroid and radius: the grasp holds the real object.
        """
        from fgs.realize.core import hypotheses_of, realize_run
        from fgs.realize.handspec import from_hand_model
        from fgs.realize.surface import mass_properties, quality_function

        world, normals = self._world(sp.name)
        if sp.source == "mesh":
            centroid, radius = sp.centroid, sp.object_radius
        else:
            centroid, radius = mass_properties(sp.vertices, sp.faces)
        q_cfg = self.cfg.quality
        quality = quality_function(centroid, radius, q_cfg.friction, q_cfg.cone_edges)
        hyps, total, plan_time = hypotheses_of(run)
        result = realize_run(world, from_hand_model(self.hand()), hyps, self.cfg.realize,
                             quality, normals, rounds_total=total, plan_time_total=plan_time)
        if result.attempts:
            return result.attempts[result.chosen if result.chosen >= 0 else -1]
        return None

    def runs(self, sp: Space, n: int, method: str, stream: str = "", realize: bool = True,
             tick=None, ids: list[int] | None = None) -> list[RunOutcome]:
        """Runs 0..n−1 (or just ``ids``) of ``sp``, planned in chunks, realized if asked."""
        key = (sp.name, sp.size, sp.source, method)
        plans = self._plans.setdefault(key, {})
        real = self._real.setdefault(key, {})
        wanted = list(range(n)) if ids is None else list(ids)
        out = []
        # A group is planned before its runs are realized, so the progress bar moves by groups.
        group = self.cfg.plan.lockstep
        for start in range(0, len(wanted), group):
            chunk = wanted[start:start + group]
            missing = [i for i in chunk if i not in plans]
            if missing:
                plans.update(zip(missing, self._plan(sp, method, missing), strict=True))
            for i in chunk:
                run = plans[i]
                if realize and run.success and i not in real:
                    real[i] = self._realize(sp, run)
                out.append(_outcome(run, real.get(i) if realize else None))
                if tick is not None:
                    tick(f"{sp.name} {sp.size} {method}")
        return out

    def close(self) -> None:
        for sim in self._sims.values():
            sim.close()
        self._sims.clear()


def partial_views(source: str) -> tuple[int, int]:
    """(views, of) of a space source: ``partial`` = (1, 1), ``partial:2/3`` = the first 2 of 3."""
    if ":" not in source:
        return 1, 1
    k, n = source.split(":", 1)[1].split("/")
    return int(k), int(n)


def _outcome(run, rz) -> RunOutcome:
    hyp = run.chosen
    last = len(run.rounds) - 1
    sel = np.asarray(run.trace_round) == last
    trace = {"theta": np.asarray(run.trace_theta)[sel], "q": np.asarray(run.trace_q)[sel],
             "r": np.asarray(run.trace_r)[sel], "level": np.asarray(run.trace_level)[sel]}
    nan3 = np.full((3, 3), np.nan)
    base = dict(
        planned=bool(run.success), rounds=len(run.rounds), plan_time_s=float(run.time_s),
        contacts=hyp.contacts if hyp is not None else nan3,
        contact_normals=hyp.contact_normals if hyp is not None else nan3,
        q_plan=hyp.q if hyp is not None else float("nan"),
        r_plan=hyp.r if hyp is not None else float("nan"),
        theta_plan=hyp.theta if hyp is not None else float("nan"),
        reason=run.reason, trace=trace,
        round_reasons=tuple(h.reason for h in run.rounds))
    if hyp is not None:
        base.update(fit_position_error=np.asarray(hyp.fit_position_error, float),
                    fit_normal_error=np.asarray(hyp.fit_normal_error, float),
                    on_tip=np.asarray(hyp.on_tip, bool))
    if rz is None:
        return RunOutcome(**base)
    reason = rz.reason or ("" if rz.stable else "realized contacts are not force closure (Q = 0)")
    point, line = (bool(rz.stable) if says is None else says
                   for says in (rz.stable_with("point"), rz.stable_with("line")))
    base.update(realized=True, stable=bool(rz.stable), stable_point=point, stable_line=line,
                q_real=float(rz.q),
                realized_contacts=np.asarray(rz.contacts, float),
                realize_time_s=float(rz.time_s), reason=reason,
                error_trace=np.asarray(rz.error_trace, float),
                palm2obj=np.asarray(rz.palm2obj, float), joints=np.asarray(rz.joints, float))
    return RunOutcome(**base)
