"""The sections of ``REPORT.md`` (:mod:`fgs.eval.report`) that read one experiment each: Fig. 6
(the table), Fig. 9 (tolerance), Figs. 11 and 12 (noisy and partial scans), Fig. 13 (the curves)
and the ablation. Each returns ``(markdown body, discussion notes)``, every number of a note
computed from the experiment's result; :func:`md_table` and :func:`fmt` format the cells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fgs.eval.results import EvalResult, table_rows


def fmt(v: Any, digits: int = 2) -> str:
    """A table cell: — for None and non-finite floats, floats to ``digits`` places."""
    if v is None:
        return "—"
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            return "—"
        return f"{float(v):.{digits}f}"
    return str(v)


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(fmt(c) if not isinstance(c, str) else c for c in r) + " |"
              for r in rows]
    return "\n".join(lines)


def _finite(vals) -> np.ndarray:
    a = np.asarray([np.nan if v is None else v for v in vals], float)
    return a[np.isfinite(a)]


def _pair(ours, theirs) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(ours, float)
    t = np.asarray(theirs, float)
    ok = np.isfinite(o) & np.isfinite(t)
    return o[ok], t[ok]


def _reason_notes(meta: dict) -> list[str]:
    """What rejected rounds and what made runs end unstable, summed over the experiment."""
    rounds: dict[str, int] = {}
    runs: dict[str, int] = {}
    for entry in (meta.get("reasons") or {}).values():
        if not isinstance(entry, dict):
            continue
        for k, v in (entry.get("rounds") or {}).items():
            rounds[k] = rounds.get(k, 0) + int(v)
        for k, v in (entry.get("runs") or {}).items():
            runs[k] = runs.get(k, 0) + int(v)
    notes = []
    total = sum(rounds.values())
    if total:
        parts = ", ".join(f"{k} {100.0 * v / total:.0f} %"
                          for k, v in sorted(rounds.items(), key=lambda kv: -kv[1]))
        notes.append(f"Final check over all {total} rounds: {parts}.")
    if runs:
        top = sorted(runs.items(), key=lambda kv: -kv[1])[:4]
        notes.append("Runs that did not end in a stable grasp, by cause: "
                     + "; ".join(f"{v}× {k}" for k, v in top) + ".")
    return notes


def rounds_se(row: dict) -> float:
    """The standard error of a row's mean rounds: ``rounds_std`` over √(runs that planned);
    NaN without two of them. A run's rounds are about geometric (docs/fit.md, "The rounds are
    fresh trials"), so at 100 runs a mean of 4 rounds carries about ± 0.35."""
    n = float(row.get("runs", 0) or 0) * float(row.get("planned_pct", np.nan)) / 100.0
    std = float(row.get("rounds_std", np.nan))
    return std / np.sqrt(n) if np.isfinite(n) and n >= 2 and np.isfinite(std) else float("nan")


def _rounds_cell(row: dict) -> str:
    se = rounds_se(row)
    return fmt(row.get("rounds_mean")) + (f" ± {se:.2f}" if np.isfinite(se) else "")


def _rounds_note(rows: list[dict]) -> str | None:
    """Which rows' rounds lie above the paper's by more than two standard errors."""
    above, within = [], 0
    for r in rows:
        m, t, se = float(r["rounds_mean"]), float(r["paper_rounds"]), rounds_se(r)
        if not (np.isfinite(m) and np.isfinite(t) and np.isfinite(se)):
            continue
        if m > t + 2 * se:
            above.append(f"{r['object']} ({r['size']}: {m:.2f} ± {se:.2f} vs {t:.2f})")
        elif m > t:
            within += 1
    if not above and not within:
        return None
    note = (f"Rounds are given ± one standard error of the mean. Above the paper's by more than "
            f"two: {', '.join(above) if above else 'none'}")
    if within:
        note += f"; above it within two: {within} row{'s' if within > 1 else ''}"
    return note + " (the paper's own figures carry sampling error too; it gives none)."


def table_section(res: EvalResult) -> tuple[str, list[str]]:
    rows = table_rows(res.tables["table"])
    body = md_table(
        ["object (size)", "#units fgs", "#units paper", "stable % fgs", "stable % paper",
         "stable %, line contacts", "distinct stable grasps", "precision %", "rounds fgs",
         "rounds paper", "s/round fgs", "s/round paper", "fit mm / deg"],
        [[f"{r['object']} ({r['size']})", fmt(r["units"], 0), fmt(r["paper_units"], 0),
          fmt(r["stable_pct"], 0), fmt(r["paper_stable_pct"], 0),
          fmt(r.get("stable_line_pct"), 0), fmt(r.get("distinct_stable"), 0),
          fmt(r.get("precision_pct"), 0), _rounds_cell(r), fmt(r["paper_rounds"]),
          fmt(r["time_per_round_s"]), fmt(r["paper_time_per_round_s"]),
          f"{fmt(r.get('fit_position_mm'), 2)} / {fmt(r.get('fit_normal_deg'), 1)}"]
         for r in rows])
    notes = ["Precision = the share of executed hypotheses (those that passed the final check) "
             "that realize stable; fit = the median over passing hypotheses of the worst "
             "finger's fit error (position, normal). Stable with line contacts = the same "
             "runs judged with each pad's contact the segment across the pad it lies along "
             "(its ends join the contact point in Q; realize.contact_extent, docs/realize.md, "
             "'Line contacts')."]
    o, t = _pair([r["stable_pct"] for r in rows], [r["paper_stable_pct"] for r in rows])
    if len(o):
        notes.append(f"Over the {len(o)} rows the paper reports, the mean stable share is "
                     f"{o.mean():.0f} % here against {t.mean():.0f} % in the paper "
                     f"({'lower' if o.mean() < t.mean() else 'higher or equal'} by "
                     f"{abs(o.mean() - t.mean()):.0f} points).")
        worse = [f"{r['object']} ({r['size']}: {r['stable_pct']:.0f} % vs {r['paper_stable_pct']:.0f} %)"
                 for r in rows if _finite([r["stable_pct"]]).size and _finite([r["paper_stable_pct"]]).size
                 and r["stable_pct"] < r["paper_stable_pct"] - 10]
        if worse:
            notes.append("More than 10 points below the paper: " + ", ".join(worse) + ".")
    ranked = [r for r in rows if _finite([r["stable_pct"]]).size]
    if ranked:
        low = min(r["stable_pct"] for r in ranked)
        lowest = [f"{r['object']} ({r['size']})" for r in ranked if r["stable_pct"] == low]
        which = (f"all {len(ranked)} rows" if len(lowest) == len(ranked)
                 else ", ".join(lowest))
        notes.append(f"The lowest stable share here is {low:.0f} % ({which}); the paper's is the "
                     "plane's (75 % with r1), which it attributes to concave parts and the Barrett "
                     "hand's few degrees of freedom.")
    o, t = _pair([r["rounds_mean"] for r in rows], [r["paper_rounds"] for r in rows])
    if len(o):
        notes.append(f"Rounds per successful run average {o.mean():.2f} here vs {t.mean():.2f} "
                     "in the paper; a round is rejected by Q = 0, by a kinematic fit of the hand "
                     "that cannot put a finger on its contact, or by a colliding fitted hand "
                     "(docs/fit.md), and those thresholds are ours (the paper gives none), so the "
                     "round counts measure our final check.")
        note = _rounds_note(rows)
        if note:
            notes.append(note)
    o, t = _pair([r["time_per_round_s"] for r in rows], [r["paper_time_per_round_s"] for r in rows])
    if len(o):
        ratio = float(np.median(t / np.maximum(o, 1e-9)))
        notes.append(f"A round takes {o.mean():.2f} s on average here vs {t.mean():.2f} s in the "
                     f"paper (median ratio paper/fgs {ratio:.1f}×); the machines and "
                     "implementations differ, so only the trend with |Ω| is comparable.")
    o, t = _pair([r["units"] for r in rows], [r["paper_units"] for r in rows])
    if len(o) >= 3:
        corr = float(np.corrcoef(np.log(np.maximum(o, 1)), np.log(np.maximum(t, 1)))[0, 1])
        notes.append(f"|Ω| differs from the paper's (median ratio fgs/paper "
                     f"{float(np.median(o / np.maximum(t, 1))):.2f}, log-correlation {corr:.2f}): "
                     "the meshes are not the paper's scans and our planarity / normal / support "
                     "thresholds are our reading of Eq. 2.")
    units = np.asarray([r["units"] for r in rows], float)
    tpr = np.asarray([r["time_per_round_s"] for r in rows], float)
    ok = np.isfinite(units) & np.isfinite(tpr) & (units > 0)
    if ok.sum() >= 3:
        c = float(np.corrcoef(np.log(units[ok]), tpr[ok])[0, 1])
        notes.append(f"Time per round vs log |Ω| correlates at {c:.2f} (the paper: larger spaces "
                     "take longer).")
    notes += _reason_notes(res.meta)
    fails = res.meta.get("failures") or {}
    if fails:
        notes.append("Without a result: " + "; ".join(f"{k}: {v}" for k, v in fails.items()) + ".")
    return body, notes


def tolerance_section(res: EvalResult) -> tuple[str, list[str]]:
    rows = table_rows(res.tables["tolerance"])
    body = md_table(["object", "error range", "grasps", "stable % (mean ± std)", "paper"],
                    [[r["object"], f"{r['range_r']:g} r ({r['range_m'] * 1e3:.1f} mm)",
                      fmt(r["grasps"], 0), f"{fmt(r['stable_pct_mean'], 1)} ± {fmt(r['stable_pct_std'], 1)}",
                      "bars (unreadable)"] for r in rows])
    notes = [f"A perturbed grasp is stable when Q > 0 for its perturbed contacts (the paper's "
             f"reading: contacts freely positioned within the range); "
             f"{fmt(rows[0]['perturbations'], 0) if rows else '?'} perturbations per grasp. "
             f"Paper: {res.meta.get('paper', '')}."]
    by_obj: dict[str, dict[float, float]] = {}
    for r in rows:
        by_obj.setdefault(r["object"], {})[r["range_r"]] = r["stable_pct_mean"]
    for obj, d in by_obj.items():
        ks = sorted(d)
        if len(ks) >= 2:
            trend = "drops" if d[ks[-1]] < d[ks[0]] else "does not drop"
            notes.append(f"{obj}: {d[ks[0]]:.0f} % within {ks[0]:g} r, {d[ks[-1]]:.0f} % within "
                         f"{ks[-1]:g} r — tolerance {trend} with the larger error.")
    return body, notes


def scanned_section(res: EvalResult, table_res: EvalResult | None) -> tuple[str, list[str]]:
    name = res.experiment
    rows = table_rows(res.tables[name])
    n_views = int(res.meta.get("views", 1)) if name == "partial" else 1
    one = {v["object"]: v for v in table_rows(res.tables["partial_views"])
           if v["views"] == 1} if "partial_views" in res.tables else {}
    if name == "noisy":
        body = md_table(["object", "#units fgs", "#units paper", "stable % fgs", "stable % paper",
                         "rounds fgs", "rounds paper", "s/round fgs", "s/round paper"],
                        [[r["object"], fmt(r["units"], 0), fmt(r.get("paper_units"), 0),
                          fmt(r.get("stable_pct"), 0), fmt(r.get("paper_stable_pct"), 0),
                          _rounds_cell(r), fmt(r.get("paper_rounds")),
                          fmt(r.get("time_per_round_s")), fmt(r.get("paper_time_per_round_s"))]
                         for r in rows])
    elif n_views > 1:
        # The row's outcome is each run's final one over up to n_views views; the true
        # single-view figures are the k = 1 rows of the views table.
        body = md_table(["object", "#units (view 1)", "cloud points (view 1)",
                         "stable % on one view", "planned % on one view",
                         f"stable % within up to {n_views} views", "views used (mean)",
                         "rounds", "planned contacts on observed surface %",
                         "realized contacts on observed surface %"],
                        [[r["object"], fmt(r["units"], 0), fmt(r.get("cloud_points"), 0),
                          fmt(one.get(r["object"], {}).get("stable_pct"), 0),
                          fmt(one.get(r["object"], {}).get("planned_pct"), 0),
                          fmt(r.get("stable_pct"), 0), fmt(r.get("views_mean")),
                          fmt(r.get("rounds_mean")), fmt(r.get("planned_observed_pct"), 0),
                          fmt(r.get("realized_observed_pct"), 0)] for r in rows])
    else:
        body = md_table(["object", "#units", "cloud points", "stable %", "rounds",
                         "planned contacts on observed surface %",
                         "realized contacts on observed surface %"],
                        [[r["object"], fmt(r["units"], 0), fmt(r.get("cloud_points"), 0),
                          fmt(r.get("stable_pct"), 0), fmt(r.get("rounds_mean")),
                          fmt(r.get("planned_observed_pct"), 0),
                          fmt(r.get("realized_observed_pct"), 0)] for r in rows])
    if name != "noisy":
        if "partial_views" in res.tables:
            body += "\n\nStable % when the robot may take up to k views (a run adds a view only "
            body += "when no grasp passed on the views it has):\n\n" + md_table(
                ["object", "views k", "viewpoint azimuths (°)", "#units", "cloud points",
                 "runs that needed k", "planned % within k", "stable % within k"],
                [[v["object"], fmt(v["views"], 0), v["azimuths_deg"], fmt(v["units"], 0),
                  fmt(v["cloud_points"], 0), fmt(v["runs_needing"], 0), fmt(v["planned_pct"], 0),
                  fmt(v["stable_pct"], 0)] for v in table_rows(res.tables["partial_views"])])
    s = res.meta.get("sensor", {})
    notes = [f"Sensor: {s.get('width')}×{s.get('height')} px, {s.get('fov_deg')}° horizontal FOV, "
             f"{s.get('distance')} m, σ = {float(s.get('noise_sigma', 0)) * 1e3:.2f} mm along the ray, "
             + (f"{s.get('views')} views" if name == "noisy" else
                f"up to {res.meta['views']} views" if res.meta.get("views", 1) > 1 else "one view")
             + "; planned on the scan, executed on the true mesh."]
    if table_res is not None:
        ref = {(r["object"], r["size"]): r for r in table_rows(table_res.tables["table"])}
        for r in rows:
            t = ref.get((r["object"], r["size"]))
            vals = [t and t["units"], r["units"], r.get("stable_pct"), t and t["stable_pct"]]
            if n_views > 1 and r["object"] in one:
                single = one[r["object"]]["stable_pct"]
                if t and _finite(vals + [single]).size == 5:
                    notes.append(f"{r['object']}: |Ω| {t['units']:.0f} → {r['units']:.0f} and "
                                 f"stable {t['stable_pct']:.0f} % → {single:.0f} % from the mesh "
                                 f"to the single-view scan ({r['stable_pct']:.0f} % within up "
                                 f"to {n_views} views).")
            elif t and _finite(vals).size == 4:
                notes.append(f"{r['object']}: |Ω| {t['units']:.0f} → {r['units']:.0f} and stable "
                             f"{t['stable_pct']:.0f} % → {r['stable_pct']:.0f} % from the mesh to "
                             f"the {'noisy' if name == 'noisy' else 'single-view'} scan.")
    if name == "noisy":
        o, t = _pair([r.get("stable_pct") for r in rows], [r.get("paper_stable_pct") for r in rows])
        if len(o):
            notes.append(f"Mean stable share {o.mean():.0f} % here vs {t.mean():.0f} % in the paper; "
                         "the paper does not give its noise level, ours is the `sensor.noise_sigma` above.")
    else:
        po = _finite([r.get("planned_observed_pct") for r in rows])
        ro = _finite([r.get("realized_observed_pct") for r in rows])
        found = _finite([one.get(r["object"], {}).get("planned_pct") if n_views > 1
                         else r.get("planned_pct") for r in rows])
        if len(found) and found.max() == 0:
            notes.append("No run found a grasp on any single view. One view shows an object from "
                         "one side: its visible normals seldom oppose each other enough for force "
                         f"closure with μ = {res.meta.get('friction', 0.5)}, and the paper notes that "
                         "the robot must then move to see graspable parts.")
        if len(po):
            notes.append(f"Planned contacts lie on the observed surface in {po.mean():.0f} % of cases "
                         "(they are fingertip units of the observed cloud); after execution on the "
                         f"true mesh {ro.mean():.0f} % do." if len(ro) else "")
    notes += _reason_notes(res.meta)
    return body, [n for n in notes if n]


def curves_section(res: EvalResult) -> tuple[str, list[str]]:
    r = table_rows(res.tables["curves"])[0]
    if not r.get("iterations"):
        fails = res.meta.get("failures") or {}
        return "No run to show.", [f"{k}: {v}" for k, v in fails.items()]
    body = md_table(["object", "iterations", "Θ first → last", "Q last", "R last",
                     "descent iterations", "contact error first → last (mm)"],
                    [[f"{r['object']} ({r['size']})", fmt(r["iterations"], 0),
                      f"{fmt(r['theta_first'], 3)} → {fmt(r['theta_last'], 3)}", fmt(r["q_last"], 3),
                      fmt(r["r_last"], 3), fmt(r["descent_iterations"], 0),
                      f"{fmt(r['error_first_m'] * 1e3, 1)} → {fmt(r['error_last_m'] * 1e3, 1)}"]])
    notes = []
    theta = res.series.get("trace/theta", np.zeros(0))
    if len(theta) > 1:
        fin = theta[np.isfinite(theta)]
        drops = int((np.diff(fin) < 0).sum())
        half = len(fin) // 2
        trend = ("increases overall" if half and fin[half:].mean() > fin[:half].mean()
                 else "does not increase overall")
        notes.append(f"Θ goes from {fin[0]:.3f} to {fin[-1]:.3f} (best {fin.max():.3f}) over "
                     f"{len(theta)} iterations; it {trend} (mean of the second half vs the first) "
                     f"with {drops} decreases. The paper describes Θ as generally increasing with "
                     "a few decreases, over 400 iterations.")
    if not r.get("stable"):
        notes.append(f"None of the {res.meta.get('runs', '?')} runs tried ended in a stable grasp; "
                     f"shown: run {fmt(r.get('run'), 0)} ({res.meta.get('reason') or 'no grasp'}).")
    err = res.series.get("descent/error_m", np.zeros(0))
    if len(err) > 1:
        ups = int((np.diff(err) > 0).sum())
        notes.append(f"The descent moves the contact error from {err[0] * 1e3:.1f} mm to "
                     f"{err[-1] * 1e3:.1f} mm in {len(err) - 1} iterations with {ups} overshoots "
                     "(the paper: 'generally decreasing but occasionally overshooting').")
    return body, notes


def ablation_section(res: EvalResult) -> tuple[str, list[str]]:
    rows = table_rows(res.tables["ablation"])
    body = md_table(["object", "method", "code", "final check", "runs", "found a grasp %",
                     "stable %", "precision %", "rounds", "time to first grasp (s)", "s/round",
                     "mean Θ"],
                    [[r["object"], r["method"], r.get("code", ""), r.get("final_check", ""),
                      fmt(r.get("runs"), 0), fmt(r.get("planned_pct"), 0),
                      fmt(r.get("stable_pct"), 0), fmt(r.get("precision_pct"), 0),
                      fmt(r.get("rounds_mean")), fmt(r.get("time_to_first_s")),
                      fmt(r.get("time_per_round_s")), fmt(r.get("theta_mean"), 3)] for r in rows])
    notes = [res.meta.get("definition", "")]
    variants = [r for r in rows if r.get("group") == "variant"]
    rows = [r for r in rows if r.get("group", "method") == "method"]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    agg = {}
    for m in methods:
        sel = [r for r in rows if r["method"] == m]
        agg[m] = (_finite([r.get("stable_pct") for r in sel]),
                  _finite([r.get("time_to_first_s") for r in sel]))
    parts = []
    for m, (a, b) in agg.items():
        if not len(a):
            continue
        first = f"{b.mean():.2f} s to a first grasp" if len(b) else "no grasp found"
        parts.append(f"{m}: {a.mean():.0f} % stable, {first}")
    if parts:
        notes.append("Averaged over objects — " + "; ".join(parts) + ".")
    planned = {m: _finite([r.get("planned_pct") for r in rows if r["method"] == m]) for m in methods}
    score = {m: (agg[m][0].mean(), planned[m].mean()) for m in methods
             if len(agg[m][0]) and len(planned[m])}
    if score:
        top = max(score.values())
        best = [m for m, v in score.items() if v == top]
        if len(best) == len(score):
            notes.append("The methods do not differ in stable share or in runs that found a grasp.")
        else:
            notes.append(f"Most stable grasps (then most runs finding one): {', '.join(best)}.")
    parts = []
    for key in dict.fromkeys((r["code"], r["final_check"]) for r in variants):
        sel = [r for r in variants if (r["code"], r["final_check"]) == key]
        st, pr = _finite([r.get("stable_pct") for r in sel]), _finite([r.get("precision_pct") for r in sel])
        rd = _finite([r.get("rounds_mean") for r in sel])
        if len(st):
            parts.append(f"{key[0]} code + {key[1]} check: {st.mean():.0f} % stable, precision "
                         f"{pr.mean() if len(pr) else float('nan'):.0f} %, "
                         f"{rd.mean() if len(rd) else float('nan'):.2f} rounds")
    if parts:
        notes.append("Hand-model variants (multilevel search), averaged over objects — "
                     + "; ".join(parts) + ".")
    return body, [n for n in notes if n]


__all__ = ["fmt", "md_table", "table_section", "tolerance_section", "scanned_section",
           "curves_section", "ablation_section"]
