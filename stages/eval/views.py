"""Fig. 12 with more views: plan on one view; when no grasp passes, add the next view.

The paper's remedy for a view without a graspable part is that "the robot can move to a
different position". Run i plans on view 1 (:func:`fgs.sensor.camera.partial_scan_poses`);
if no hypothesis passes the final check, run i plans again on the cloud of views 1–2, then
1–3, ... up to ``eval.partial_views``. The run keeps the outcome of the first cloud it found a
grasp on (or of the last). The table ``partial_views`` gives, per object and number of views
k, the viewpoints, the cloud, and the stable % reached when the robot may take up to k views.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fgs.eval.outcome import RunOutcome, Space
from fgs.eval.results import EvalResult, make_table
from fgs.sensor.camera import partial_azimuths


def views_source(k: int, of: int) -> str:
    """The space source of the first ``k`` of ``of`` partial viewpoints."""
    return "partial" if of == 1 else f"partial:{k}/{of}"


def partial_views(pipe: Any, runs: int, tick, helpers: dict[str, Any]) -> EvalResult:
    """The ``partial`` experiment with up to ``eval.partial_views`` views per run.

    ``helpers``: ``summary``, ``series``, ``reasons``, ``space_or_none``, ``share_pct`` of
    :mod:`fgs.eval.experiments` (passed in to avoid an import cycle).
    """
    cfg = pipe.cfg.eval
    n_views = cfg.partial_views
    azimuths = partial_azimuths(pipe.cfg.sensor, n_views, n_views)
    t0 = time.perf_counter()
    rows, view_rows, series, failures, reasons = [], [], {}, {}, {}
    for name in cfg.tolerance_objects:
        final: dict[int, tuple[RunOutcome, int, Space]] = {}
        remaining = list(range(runs))
        ticks = 0
        spaces: list[Space] = []
        for k in range(1, n_views + 1):
            sp = helpers["space_or_none"](pipe, name, cfg.fingertip, views_source(k, n_views),
                                          failures)
            if sp is None:
                continue
            spaces.append(sp)

            def counted(label: str) -> None:
                nonlocal ticks
                ticks += 1
                tick(label)

            outs = pipe.runs(sp, runs, "multilevel", f"eval/partial/{name}", True, counted,
                             ids=remaining)
            for i, o in zip(remaining, outs, strict=True):
                if o.planned or k == n_views:
                    final[i] = (o, k, sp)
            remaining = [i for i, o in zip(remaining, outs, strict=True) if not o.planned]
            done = [v for v in final.values() if v[1] <= k]
            view_rows.append({
                "object": name, "size": cfg.fingertip, "views": k,
                "azimuths_deg": ", ".join(f"{a:.0f}" for a in azimuths[:k]),
                "units": sp.units, "cloud_points": len(sp.points),
                "runs_needing": sum(1 for v in final.values() if v[1] == k),
                "planned_pct": 100.0 * sum(v[0].planned for v in done) / runs,
                "stable_pct": 100.0 * sum(v[0].stable for v in done) / runs,
            })
            if not remaining:
                break
        for _ in range(runs * n_views - ticks):
            tick(name)
        row: dict[str, Any] = {"object": name, "size": cfg.fingertip}
        if not final:
            rows.append({**row, "units": 0, "runs": 0})
            continue
        outs = [final[i][0] for i in sorted(final)]
        used = np.array([final[i][1] for i in sorted(final)])
        row.update(units=spaces[0].units, cloud_points=len(spaces[0].points),
                   **helpers["summary"](outs), views_mean=float(used.mean()),
                   views_max=int(used.max()))
        tol = cfg.observed_distance
        planned = [(o.contacts, sp.observed) for o, _, sp in final.values() if o.planned]
        realized = [(o.realized_contacts, sp.observed) for o, _, sp in final.values()
                    if o.realized]
        row["planned_observed_pct"] = _mean_share(planned, tol, helpers["share_pct"])
        row["realized_observed_pct"] = _mean_share(realized, tol, helpers["share_pct"])
        rows.append(row)
        series.update(helpers["series"](name, outs))
        series[f"{name}/views_used"] = used
        stride = max(1, len(spaces[0].points) // 20000)
        series[f"{name}/cloud"] = np.hstack([spaces[0].points, spaces[0].normals])[::stride]
        reasons[name] = helpers["reasons"](outs)
    cols = ["object", "size", "units", "cloud_points", "runs", "stable_pct", "planned_pct",
            "rounds_mean", "rounds_std", "time_per_round_s", "realize_time_s", "views_mean",
            "views_max", "planned_observed_pct", "realized_observed_pct"]
    view_cols = ["object", "size", "views", "azimuths_deg", "units", "cloud_points",
                 "runs_needing", "planned_pct", "stable_pct"]
    return EvalResult("partial", {"partial": make_table(rows, cols),
                                  "partial_views": make_table(view_rows, view_cols)},
                      series, {"runs": runs, "failures": failures, "reasons": reasons,
                               "sensor": pipe.cfg.section("sensor"),
                               "friction": pipe.cfg.quality.friction, "views": n_views,
                               "azimuths_deg": azimuths},
                      time.perf_counter() - t0)


def _mean_share(pairs: list[tuple[np.ndarray, np.ndarray]], tol: float, share_pct) -> float:
    """Share (%) of contacts on the observed surface of the cloud each run planned on."""
    if not pairs:
        return float("nan")
    shares = [share_pct(np.asarray(c).reshape(1, 3, 3), obs, tol) for c, obs in pairs]
    return float(np.nanmean(shares))
