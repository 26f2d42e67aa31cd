"""A row of an experiment's table from its runs: the figures every experiment reports.

:func:`summarize` gives the stable share (and the point- and line-contact judgements of the same
runs), the planning success, the precision of the final check, the fit's median errors, rounds
and time per round; :func:`reasons_of` why runs did not end stable and every round's final-check
outcome; :func:`series_of` the per-run arrays an experiment's artifact keeps.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fgs.eval.outcome import RunOutcome
from fgs.eval.results import mean_std


def summarize(outcomes: list[RunOutcome]) -> dict[str, float]:
    """Stable %, planning success %, rounds (mean over runs that produced a grasp), time/round."""
    n = len(outcomes)
    if n == 0:
        return {"runs": 0}
    planned = [o for o in outcomes if o.planned]
    rounds = [o.rounds for o in planned]
    total_rounds = sum(o.rounds for o in outcomes)
    total_time = sum(o.plan_time_s for o in outcomes)
    rm, rs = mean_std(rounds)
    realized = [o for o in planned if o.realized]
    pos = [float(np.max(o.fit_position_error)) for o in planned]
    nrm = [float(np.max(o.fit_normal_error)) for o in planned]
    return {
        "runs": n,
        "stable_pct": 100.0 * sum(o.stable for o in outcomes) / n,
        # the same runs judged with one point per pad (the paper's model of a contact) and
        # with each pad's contact segment (docs/realize.md, "Line contacts")
        "stable_point_pct": 100.0 * sum(o.stable_point for o in outcomes) / n,
        "stable_line_pct": 100.0 * sum(o.stable_line for o in outcomes) / n,
        "distinct_stable": distinct_stable(outcomes),
        "planned_pct": 100.0 * len(planned) / n,
        # of the hypotheses that passed the final check and were executed, the share stable
        "precision_pct": 100.0 * sum(o.stable for o in realized) / len(realized)
        if realized else np.nan,
        "fit_position_mm": 1e3 * float(np.nanmedian(pos)) if planned and np.isfinite(pos).any()
        else np.nan,
        "fit_normal_deg": float(np.degrees(np.nanmedian(nrm))) if planned and
        np.isfinite(nrm).any() else np.nan,
        "tip_pct": 100.0 * float(np.mean([o.on_tip.mean() for o in planned])) if planned
        else np.nan,
        "rounds_mean": rm,
        "rounds_std": rs,
        # no rounds (a space without force closure is not searched): no time per round
        "time_per_round_s": total_time / total_rounds if total_rounds else np.nan,
        "realize_time_s": mean_std([o.realize_time_s for o in outcomes if o.realized])[0],
        "q_real_mean": mean_std([o.q_real for o in outcomes if o.stable])[0],
    }


def distinct_stable(outcomes: list[RunOutcome]) -> int:
    """Stable runs that end in the same grasp counted once (:mod:`fgs.realize.distinct`)."""
    from fgs.realize.distinct import count_distinct

    st = [o for o in outcomes if o.stable]
    return count_distinct(np.array([o.palm2obj for o in st]).reshape(-1, 4, 4),
                          np.array([o.joints for o in st]).reshape(len(st), 8) if st else np.zeros((0, 8)))


def reasons_of(outcomes: list[RunOutcome]) -> dict[str, Any]:
    """Why runs did not end stable, and the final-check outcome of every round."""
    runs: dict[str, int] = {}
    rounds: dict[str, int] = {}
    for o in outcomes:
        if not o.stable:
            key = (o.reason or "unstable")[:100]
            runs[key] = runs.get(key, 0) + 1
        for r in o.round_reasons:
            rounds[r or "passed"] = rounds.get(r or "passed", 0) + 1
    return {"runs": runs, "rounds": rounds}


def series_of(prefix: str, outcomes: list[RunOutcome]) -> dict[str, np.ndarray]:
    return {
        f"{prefix}/stable": np.array([o.stable for o in outcomes], bool),
        f"{prefix}/planned": np.array([o.planned for o in outcomes], bool),
        f"{prefix}/rounds": np.array([o.rounds for o in outcomes], np.int64),
        f"{prefix}/plan_time_s": np.array([o.plan_time_s for o in outcomes]),
        f"{prefix}/q_real": np.array([o.q_real for o in outcomes]),
        f"{prefix}/contacts": np.array([o.contacts for o in outcomes]).reshape(-1, 3, 3),
        f"{prefix}/realized_contacts": np.array([o.realized_contacts for o in outcomes]).reshape(-1, 3, 3),
    }


__all__ = ["summarize", "distinct_stable", "reasons_of", "series_of"]
