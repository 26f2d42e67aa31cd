"""The paper's experiments (docs/CONVENTIONS.md §8) over a pipeline: each returns an :class:`EvalResult`.

An experiment only needs ``pipe.space(object, size, source) -> Space`` and
``pipe.runs(space, n, method, stream, realize) -> list[RunOutcome]`` (see
:mod:`fgs.eval.pipeline`), so it can be tested with a fake pipeline. ``tick(label)`` is called
after every unit of work (one run); :func:`work_units` says how many there will be.
Runs of an experiment draw from generator streams named after the experiment, object and size,
so experiments are independent of each other and of the order they run in.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from fgs.errors import FgsError
from fgs.eval import paper
from fgs.eval.outcome import RunOutcome, Space
from fgs.eval.results import EvalResult, make_table, mean_std
from fgs.eval.summary import reasons_of, series_of, summarize
from fgs.eval.tolerance import observed_share, perturbed_quality
from fgs.rng import run_rng

log = logging.getLogger(__name__)
Tick = Callable[[str], None]


class Pipeline(Protocol):
    cfg: Any

    def space(self, name: str, size: str, source: str = "mesh") -> Space: ...

    def runs(self, space: Space, n: int, method: str, stream: str, realize: bool = True,
             tick: Tick | None = None, ids: list[int] | None = None) -> list[RunOutcome]: ...

    def variant(self, **sections: dict[str, Any]) -> Pipeline: ...

    def close(self) -> None: ...


def _noop(_: str) -> None:
    pass


def _space_or_none(pipe: Pipeline, name: str, size: str, source: str,
                   failures: dict[str, str]) -> Space | None:
    try:
        return pipe.space(name, size, source)
    except FgsError as exc:  # an object without units is a result of the experiment
        failures[f"{name}/{size}/{source}"] = str(exc)
        log.warning("%s/%s (%s): %s", name, size, source, exc)
        return None


def _try_runs(pipe: Pipeline, space: Space, n: int, method: str, stream: str, realize: bool,
              tick: Tick, failures: dict[str, str]) -> list[RunOutcome] | None:
    """``pipe.runs`` with a stage's one-line error recorded as a failure of this object (the
    experiment goes on with the next); the ticks still add up to ``n``."""
    done = 0

    def counted(label: str) -> None:
        nonlocal done
        done += 1
        tick(label)

    try:
        return pipe.runs(space, n, method, stream, realize, counted)
    except FgsError as exc:
        failures[f"{space.name}/{space.size}/{space.source}/{method}"] = str(exc)
        log.warning("%s/%s (%s, %s): %s", space.name, space.size, space.source, method, exc)
        for _ in range(n - done):
            tick(space.name)
        return None


# --- Fig. 6 ---------------------------------------------------------------------------------

def table(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    cfg = pipe.cfg.eval
    t0 = time.perf_counter()
    rows, series, failures, reasons = [], {}, {}, {}
    for name in cfg.objects:
        for size in cfg.sizes:
            p_units, p_stable, p_rounds, p_time = paper.table_row(name, size)
            row: dict[str, Any] = {"object": name, "size": size}
            space = _space_or_none(pipe, name, size, "mesh", failures)
            outs = None
            t_obj = time.perf_counter()
            if space is None:
                row.update(units=0, runs=0)
                for _ in range(runs):
                    tick(f"{name} {size}")
            else:
                outs = _try_runs(pipe, space, runs, "multilevel", f"eval/table/{name}/{size}",
                                 True, tick, failures)
                row.update(units=space.searched_units)
            if outs is not None:
                row.update(**summarize(outs))
                row["wall_s"] = time.perf_counter() - t_obj
                series.update(series_of(f"{name}/{size}", outs))
                reasons[f"{name}/{size}"] = reasons_of(outs)
            row.update(paper_units=p_units, paper_stable_pct=p_stable, paper_rounds=p_rounds,
                       paper_time_per_round_s=p_time)
            rows.append(row)
    cols = ["object", "size", "units", "runs", "stable_pct", "stable_point_pct",
            "stable_line_pct", "distinct_stable", "planned_pct",
            "precision_pct", "rounds_mean", "rounds_std", "time_per_round_s", "realize_time_s",
            "q_real_mean", "fit_position_mm", "fit_normal_deg", "tip_pct", "wall_s",
            "paper_units", "paper_stable_pct", "paper_rounds", "paper_time_per_round_s"]
    return EvalResult("table", {"table": make_table(rows, cols)}, series,
                      {"runs": runs, "failures": failures, "reasons": reasons},
                      time.perf_counter() - t0)


# --- Fig. 9 ---------------------------------------------------------------------------------

def tolerance(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    cfg = pipe.cfg.eval
    q_cfg = pipe.cfg.quality
    t0 = time.perf_counter()
    rows, series, failures = [], {}, {}
    for name in cfg.tolerance_objects:
        space = _space_or_none(pipe, name, cfg.fingertip, "mesh", failures)
        if space is None:
            for _ in range(runs):
                tick(name)
            continue
        # The same stream as the table experiment: the same synthesized grasps.
        outs = _try_runs(pipe, space, runs, "multilevel", f"eval/table/{name}/{cfg.fingertip}",
                         False, tick, failures)
        good = [o for o in outs or [] if o.planned and o.q_plan > 0]
        if not good:
            failures.setdefault(name, "no synthesized grasp passed the final check")
            continue
        contacts = np.array([o.contacts for o in good])
        normals = np.array([o.contact_normals for o in good])
        for j, factor in enumerate(cfg.tolerance_ranges):
            rng = run_rng(pipe.cfg.seed, f"eval/tolerance/{name}", j)
            q = perturbed_quality(contacts, normals, space.points, space.normals, space.centroid,
                                  space.object_radius, factor * space.radius,
                                  cfg.tolerance_perturbations, rng, q_cfg.friction,
                                  q_cfg.cone_edges)
            pct = 100.0 * (q > 0).mean(1)
            m, s = mean_std(pct)
            rows.append({"object": name, "size": cfg.fingertip, "range_r": factor,
                         "range_m": factor * space.radius, "grasps": len(good),
                         "perturbations": cfg.tolerance_perturbations,
                         "stable_pct_mean": m, "stable_pct_std": s})
            series[f"{name}/range{j}/stable_pct"] = pct
            series[f"{name}/range{j}/q"] = q
    cols = ["object", "size", "range_r", "range_m", "grasps", "perturbations", "stable_pct_mean",
            "stable_pct_std"]
    return EvalResult("tolerance", {"tolerance": make_table(rows, cols)}, series,
                      {"runs": runs, "failures": failures, "paper": paper.TOLERANCE_NOTE,
                       "definition": "perturbed grasp stable = Q > 0 of the perturbed contacts"},
                      time.perf_counter() - t0)


# --- Fig. 11 and Fig. 12 ----------------------------------------------------------------------

def _share_pct(contacts: np.ndarray, observed: np.ndarray, tol: float) -> float:
    if len(contacts) == 0:
        return float("nan")
    return 100.0 * float(observed_share(contacts, observed, tol).mean())


def _scanned(pipe: Pipeline, runs: int, tick: Tick, source: str) -> EvalResult:
    cfg = pipe.cfg.eval
    t0 = time.perf_counter()
    rows, series, failures, reasons = [], {}, {}, {}
    for name in cfg.tolerance_objects:
        row: dict[str, Any] = {"object": name, "size": cfg.fingertip}
        if source == "noisy" and name in paper.NOISY:
            pu, ps, pr, pt = paper.NOISY[name]
            row.update(paper_units=pu, paper_stable_pct=ps, paper_rounds=pr,
                       paper_time_per_round_s=pt)
        space = _space_or_none(pipe, name, cfg.fingertip, source, failures)
        if space is None:
            row.update(units=0, runs=0)
            for _ in range(runs):
                tick(name)
        outs = None
        if space is not None:
            row.update(units=space.units, cloud_points=len(space.points))
            outs = _try_runs(pipe, space, runs, "multilevel", f"eval/{source}/{name}", True, tick,
                             failures)
            row.update(units=space.searched_units)
        if outs is not None:
            row.update(**summarize(outs))
            planned = np.array([o.contacts for o in outs if o.planned]).reshape(-1, 3, 3)
            realized = np.array([o.realized_contacts for o in outs if o.realized]).reshape(-1, 3, 3)
            tol = cfg.observed_distance
            if source == "partial":
                # Contacts the search produced lie on units, i.e. on observed points; the
                # realized ones may slide off them onto parts the camera never saw.
                row["planned_observed_pct"] = _share_pct(planned, space.observed, tol)
                row["realized_observed_pct"] = _share_pct(realized, space.observed, tol)
            series.update(series_of(name, outs))
            # A regular subsample of the scanned cloud, for the figure (the eval file stays small).
            stride = max(1, len(space.points) // 20000)
            series[f"{name}/cloud"] = np.hstack([space.points, space.normals])[::stride]
            reasons[name] = reasons_of(outs)
        rows.append(row)
    cols = ["object", "size", "units", "cloud_points", "runs", "stable_pct", "planned_pct",
            "rounds_mean", "rounds_std", "time_per_round_s", "realize_time_s"]
    if source == "noisy":
        cols += ["paper_units", "paper_stable_pct", "paper_rounds", "paper_time_per_round_s"]
    else:
        cols += ["planned_observed_pct", "realized_observed_pct"]
    sensor = pipe.cfg.section("sensor")
    return EvalResult(source, {source: make_table(rows, cols)}, series,
                      {"runs": runs, "failures": failures, "reasons": reasons, "sensor": sensor,
                       "friction": pipe.cfg.quality.friction},
                      time.perf_counter() - t0)


def noisy(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    return _scanned(pipe, runs, tick, "noisy")


def partial(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    if pipe.cfg.eval.partial_views > 1:
        from fgs.eval.views import partial_views

        return partial_views(pipe, runs, tick, {
            "summary": summarize, "series": series_of, "reasons": reasons_of,
            "space_or_none": _space_or_none, "share_pct": _share_pct})
    return _scanned(pipe, runs, tick, "partial")


# --- Fig. 13 ----------------------------------------------------------------------------------

def curves(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    """Up to 10 runs on ``eval.curves_object``; the traces of the first stable one (else the
    first executed one, else run 0)."""
    cfg = pipe.cfg.eval
    t0 = time.perf_counter()
    n = max(1, min(runs, 10))
    failures: dict[str, str] = {}
    space = _space_or_none(pipe, cfg.curves_object, cfg.fingertip, "mesh", failures)
    outs = None
    if space is not None:
        outs = _try_runs(pipe, space, n, "multilevel", f"eval/curves/{cfg.curves_object}", True,
                         tick, failures)
    else:
        for _ in range(n):
            tick(cfg.curves_object)
    if not outs:
        row = {"object": cfg.curves_object, "size": cfg.fingertip, "iterations": 0}
        return EvalResult("curves", {"curves": make_table([row])}, {},
                          {"runs": n, "failures": failures}, time.perf_counter() - t0)
    # The first stable run; else the first executed one (it has a descent curve); else run 0.
    pick = next((i for i, o in enumerate(outs) if o.stable),
                next((i for i, o in enumerate(outs) if o.realized and len(o.error_trace)), 0))
    o = outs[pick]
    series = {f"trace/{k}": np.asarray(v) for k, v in o.trace.items()}
    series["descent/error_m"] = np.asarray(o.error_trace, float)
    theta = series.get("trace/theta", np.zeros(0))
    err = series["descent/error_m"]
    row = {"object": cfg.curves_object, "size": cfg.fingertip, "run": pick,
           "iterations": len(theta), "stable": float(o.stable),
           "theta_first": float(theta[0]) if len(theta) else np.nan,
           "theta_last": float(theta[-1]) if len(theta) else np.nan,
           "q_last": float(series["trace/q"][-1]) if len(series.get("trace/q", [])) else np.nan,
           "r_last": float(series["trace/r"][-1]) if len(series.get("trace/r", [])) else np.nan,
           "descent_iterations": max(len(err) - 1, 0),
           "error_first_m": float(err[0]) if len(err) else np.nan,
           "error_last_m": float(err[-1]) if len(err) else np.nan}
    return EvalResult("curves", {"curves": make_table([row])}, series,
                      {"runs": len(outs), "reason": o.reason, "failures": failures},
                      time.perf_counter() - t0)


# --- ablation ---------------------------------------------------------------------------------

def _ablation_row(pipe: Pipeline, space: Space | None, name: str, runs: int, method: str,
                  stream: str, tick: Tick, failures: dict[str, str],
                  series: dict[str, np.ndarray], key: str, row: dict[str, Any]) -> dict[str, Any]:
    if space is None:
        for _ in range(runs):
            tick(f"{name} {method}")
        return row
    outs = _try_runs(pipe, space, runs, method, stream, True, tick, failures)
    if outs is None:
        return row
    s = summarize(outs)
    first = [o.plan_time_s for o in outs if o.planned]
    row.update(units=space.searched_units, runs=s["runs"], planned_pct=s["planned_pct"],
               stable_pct=s["stable_pct"], precision_pct=s["precision_pct"],
               rounds_mean=s["rounds_mean"], time_to_first_s=mean_std(first)[0],
               time_per_round_s=s["time_per_round_s"], fit_position_mm=s["fit_position_mm"],
               fit_normal_deg=s["fit_normal_deg"],
               theta_mean=mean_std([o.theta_plan for o in outs if o.planned])[0])
    series.update(series_of(key, outs))
    return row


def ablation(pipe: Pipeline, runs: int, tick: Tick = _noop) -> EvalResult:
    """Multilevel vs flat vs random search under the plan stage's common budget, then the
    hand-model variants (``eval.ablation_variants``: contact code × final check) with the
    multilevel search."""
    cfg = pipe.cfg.eval
    code, check = pipe.cfg.reach.code, pipe.cfg.plan.final_check
    t0 = time.perf_counter()
    rows, series, failures = [], {}, {}
    for name in cfg.ablation_objects:
        space = _space_or_none(pipe, name, cfg.fingertip, "mesh", failures)
        for method in cfg.ablation_methods:
            row = {"object": name, "size": cfg.fingertip, "method": method, "group": "method",
                   "code": code, "final_check": check}
            rows.append(_ablation_row(pipe, space, name, runs, method, f"eval/ablation/{name}",
                                      tick, failures, series, f"{name}/{method}", row))
    for variant in cfg.ablation_variants:
        v_code, v_check = variant.split("/")
        vp = pipe.variant(reach={"code": v_code}, plan={"final_check": v_check})
        try:
            for name in cfg.ablation_objects:
                space = _space_or_none(vp, name, cfg.fingertip, "mesh", failures)
                row = {"object": name, "size": cfg.fingertip, "method": "multilevel",
                       "group": "variant", "code": v_code, "final_check": v_check}
                rows.append(_ablation_row(vp, space, name, runs, "multilevel",
                                          f"eval/ablation/{name}", tick, failures, series,
                                          f"{name}/{v_code}-{v_check}", row))
        finally:
            if vp is not pipe:
                vp.close()
    cols = ["object", "size", "method", "group", "code", "final_check", "units", "runs", "planned_pct",
            "stable_pct", "precision_pct", "rounds_mean", "time_to_first_s", "time_per_round_s",
            "fit_position_mm", "fit_normal_deg", "theta_mean"]
    return EvalResult("ablation", {"ablation": make_table(rows, cols)}, series,
                      {"runs": runs, "failures": failures,
                       "definition": "time_to_first_s = planning time until the first hypothesis "
                                     "that passes the final check (mean over runs that found one); "
                                     "precision_pct = stable share of the executed hypotheses"},
                      time.perf_counter() - t0)


EXPERIMENTS: dict[str, Callable[..., EvalResult]] = {
    "table": table, "tolerance": tolerance, "noisy": noisy, "partial": partial,
    "curves": curves, "ablation": ablation,
}


def default_runs(cfg: Any, experiment: str) -> int:
    e = cfg.eval
    return {"tolerance": e.tolerance_grasps, "ablation": e.ablation_runs, "curves": 5}.get(
        experiment, e.runs)


def work_units(cfg: Any, experiment: str, runs: int) -> int:
    """How many times ``tick`` will be called."""
    e = cfg.eval
    return {
        "table": len(e.objects) * len(e.sizes) * runs,
        "tolerance": len(e.tolerance_objects) * runs,
        "noisy": len(e.tolerance_objects) * runs,
        "partial": len(e.tolerance_objects) * runs * e.partial_views,
        "curves": max(1, min(runs, 10)),
        "ablation": len(e.ablation_objects) * (len(e.ablation_methods)
                                               + len(e.ablation_variants)) * runs,
    }[experiment]
