"""Fig. 6 at several root seeds, side by side (our addition to the paper's protocol).

Every figure of one table comes from one root seed, which draws the cloud, the fingertip units,
the reach set, the plans and the realization. A row's rounds vary several-fold between seeds
(docs/eval.md, "Other seeds"), so a single table is a sample, not the project's number.
``make seeds`` writes one table per seed into ``DIR/seed-S/`` and ``fgs eval report DIR``
combines them here: per row the stable share and the rounds at each seed, their mean, the
worst seed, and the paper's figures. Pure: rows in, rows and markdown out (no files).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fgs.eval.sections import fmt, md_table

#: the per-seed columns taken from each table row
PER_SEED = ("stable_pct", "rounds_mean", "planned_pct", "units")


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def combine(tables: Mapping[int, Sequence[Mapping[str, Any]]]) -> list[dict[str, Any]]:
    """One row per (object, size) over ``tables`` (seed -> the Fig. 6 table's row dicts): the
    columns of :data:`PER_SEED` per seed (``stable_pct_s7`` ...), the mean over the seeds
    that have the row (``stable_pct_mean``, ``rounds_mean_mean``), the lowest stable share and
    the most rounds (``stable_pct_min``, ``rounds_mean_max``), and the paper's figures. A row
    missing at a seed, or without a grasp there, is NaN at that seed; a seed without a stable
    run counts 0 % (runs were made, none stable)."""
    seeds = sorted(tables)
    keys: dict[tuple[str, str], dict[str, Any]] = {}
    for s in seeds:
        for r in tables[s]:
            key = (str(r["object"]), str(r["size"]))
            # every seed's columns NaN until that seed's table has the row
            row = keys.setdefault(key, {"object": key[0], "size": key[1],
                                        "paper_stable_pct": _num(r.get("paper_stable_pct")),
                                        "paper_rounds": _num(r.get("paper_rounds")),
                                        **{f"{c}_s{t}": float("nan") for t in seeds
                                           for c in PER_SEED}})
            for c in PER_SEED:
                v = _num(r.get(c))
                if c == "stable_pct" and not np.isfinite(v) and _num(r.get("runs")) > 0:
                    v = 0.0
                row[f"{c}_s{s}"] = v
    out = []
    for row in keys.values():
        stable = np.array([row[f"stable_pct_s{s}"] for s in seeds], float)
        rounds = np.array([row[f"rounds_mean_s{s}"] for s in seeds], float)
        row["stable_pct_mean"] = _mean(stable)
        row["stable_pct_min"] = float(np.nanmin(stable)) if np.isfinite(stable).any() else np.nan
        row["rounds_mean_mean"] = _mean(rounds)
        row["rounds_mean_max"] = float(np.nanmax(rounds)) if np.isfinite(rounds).any() else np.nan
        out.append(row)
    return out


def _mean(v: np.ndarray) -> float:
    ok = np.isfinite(v)
    return float(v[ok].mean()) if ok.any() else float("nan")


def seeds_section(rows: Sequence[Mapping[str, Any]], seeds: Sequence[int]
                  ) -> tuple[str, list[str]]:
    """The report's markdown for :func:`combine`'s ``rows``: ``(table, notes)``, formatted as
    the rest of the report (:mod:`fgs.eval.sections`)."""
    seeds = list(seeds)
    header = (["object (size)"] + [f"stable % s{s}" for s in seeds] + ["stable % mean",
              "stable % paper"] + [f"rounds s{s}" for s in seeds] + ["rounds mean",
                                                                       "rounds paper"])
    body = md_table(header, [
        [f"{r['object']} ({r['size']})"] + [fmt(r[f"stable_pct_s{s}"], 0) for s in seeds]
        + [fmt(r["stable_pct_mean"], 1), fmt(r["paper_stable_pct"], 0)]
        + [fmt(r[f"rounds_mean_s{s}"], 2) for s in seeds]
        + [fmt(r["rounds_mean_mean"], 2), fmt(r["paper_rounds"], 2)] for r in rows])
    notes = [f"One Fig. 6 table per root seed ({', '.join(map(str, seeds))}; `make seeds`, "
             "tables in seed-S/): each seed draws its own cloud, units, reach set, plans and "
             "realization. Mean = over the seeds; a seed where the row's runs found no grasp "
             "counts 0 % stable and has no rounds, one without runs (fewer than 3 units) "
             "is —."]
    paper = [r for r in rows if np.isfinite(r["paper_stable_pct"])]
    if paper:
        per_seed = [_mean(np.array([r[f"stable_pct_s{s}"] for r in paper], float))
                    for s in seeds]
        notes.append(f"Over the {len(paper)} rows the paper reports, the mean stable share is "
                     + ", ".join(f"{v:.1f} % at seed {s}" for s, v in zip(seeds, per_seed,
                                                                          strict=True))
                     + f", against the paper's {np.mean([r['paper_stable_pct'] for r in paper]):.1f} %.")
        every = [r for r in paper if np.isfinite(r["stable_pct_min"])
                 and r["stable_pct_min"] >= r["paper_stable_pct"]]
        notes.append(f"At or above the paper's stable share at every seed: {len(every)} of "
                     f"{len(paper)} rows.")
    slow = [f"{r['object']} ({r['size']}: {r['rounds_mean_mean']:.2f} against "
            f"{r['paper_rounds']:.2f})" for r in rows
            if np.isfinite(r["paper_rounds"]) and np.isfinite(r["rounds_mean_mean"])
            and r["rounds_mean_mean"] > r["paper_rounds"]]
    if slow:
        notes.append("More rounds than the paper, mean over the seeds: " + ", ".join(slow) + ".")
    return body, notes


__all__ = ["combine", "seeds_section", "PER_SEED"]
