"""The hold section of ``REPORT.md`` (from ``hold.h5`` of ``fgs eval hold``, e.g. ``make hold``).

Every sentence that depends on a number is computed from the result; the targets compared
against are the dynamic hold test's (docs/hold.md): at least 90 % of the stable grasps hold per
object, the controls at most 5 %.
"""

from __future__ import annotations

import numpy as np

from fgs.eval.results import EvalResult, table_rows
from fgs.eval.sections import fmt, md_table
from fgs.realize.hold import DIRECTIONS

#: the targets of the hold test (docs/hold.md), %
HOLD_TARGET, CONTROL_TARGET = 90.0, 5.0


def hold_section(res: EvalResult) -> tuple[str, list[str]]:
    """``(markdown table, discussion notes)``, formatted as the rest of the report
    (:mod:`fgs.eval.sections`)."""
    rows = table_rows(res.tables["hold"])
    header = (["object", "size", "runs", "stable %", "distinct stable", "tested", "hold %"]
              + list(DIRECTIONS)
              + ["3 fingers on after squeeze %", "backed off: hold %", "still gripping %",
                 "released: hold %", "fingers open: hold %"])
    body = md_table(header, [
        [r["object"], r["size"], fmt(r["runs"], 0), fmt(r["stable_pct"], 0),
         fmt(r["distinct_stable"], 0), fmt(r["tested"], 0), fmt(r["hold_pct"], 0)]
        + [fmt(r[f"hold_{d}_pct"], 0) for d in DIRECTIONS]
        + [fmt(r.get("gripping_pct"), 0), fmt(r["backoff_hold_pct"], 0),
           fmt(r.get("backoff_gripping_pct"), 0), fmt(r.get("backoff_released_hold_pct"), 0),
           fmt(r["open_hold_pct"], 0)] for r in rows])
    notes = [_setup(res)]
    tested = [r for r in rows if r["tested"] > 0]
    if tested:
        low = [r["object"] for r in tested if not r["hold_pct"] >= HOLD_TARGET]
        hold = np.array([r["hold_pct"] for r in tested])
        notes.append(f"{hold.min():.0f}–{hold.max():.0f} % of the stable grasps hold in all six "
                     f"directions; " + (f"below the {HOLD_TARGET:.0f} % target: {', '.join(low)}."
                                        if low else f"every object meets the {HOLD_TARGET:.0f} % "
                                        "target."))
        notes += _control_notes(tested)
    untested = [r["object"] for r in rows if r["tested"] == 0]
    if untested:
        notes.append(f"No stable grasp to test: {', '.join(untested)}.")
    sens = sensitivity_table(res, fmt, md_table)
    if sens:
        body += "\n\nHold % of the stable grasps with one setting changed at a time:\n\n" + sens
    return body, notes


def sensitivity_table(res: EvalResult, fmt, md_table) -> str:
    """Hold % per object and setting (one changed at a time), or '' without a sweep."""
    if "sensitivity" not in res.tables:
        return ""
    rows = table_rows(res.tables["sensitivity"])
    keys = list(dict.fromkeys((r["parameter"], r["value"]) for r in rows))
    objects = list(dict.fromkeys((r["object"], r["size"]) for r in rows))
    by = {(r["object"], r["size"], r["parameter"], r["value"]): r["hold_pct"] for r in rows}
    return md_table(["object"] + [f"{p} {v:g}" for p, v in keys],
                    [[f"{o} ({s})"] + [fmt(by.get((o, s, p, v)), 0) for p, v in keys]
                     for o, s in objects])


def _setup(res: EvalResult) -> str:
    h = res.meta.get("hold", {}) or {}
    drive = "non-backdrivable (worm gear)" if h.get("worm", False) else "backdrivable"
    return (f"Each stable grasp's hand squeezes a {h.get('mass', '?')} kg object "
            f"(friction {res.meta.get('friction', '?')}, "
            f"{_contact(h.get('spinning', 0.0))}, finger torque bound "
            f"{h.get('torque', '?')} N m, {drive} finger joints), then gravity acts along each "
            f"direction in turn; it holds when the object stays within "
            f"{1e3 * float(h.get('max_shift', float('nan'))):.0f} mm and "
            f"{h.get('max_turn_deg', '?')}° (docs/hold.md).")


def _contact(spinning) -> str:
    s = float(spinning or 0.0)
    return "point contacts" if s <= 0 else f"pad contacts with {1e3 * s:g} mm torsional friction"


def _control_notes(rows: list[dict]) -> list[str]:
    back = np.array([r["backoff_hold_pct"] for r in rows])
    grip = np.array([r.get("backoff_gripping_pct", np.nan) for r in rows], float)
    rel = np.array([r.get("backoff_released_hold_pct", np.nan) for r in rows], float)
    opened = np.array([r["open_hold_pct"] for r in rows])
    notes = [f"Fingers open: {opened.max():.0f} % hold at most (target ≤ {CONTROL_TARGET:.0f} %)."]
    text = (f"Palm backed off along its approach: {back.min():.0f}–{back.max():.0f} % hold")
    if np.isfinite(grip).any():
        text += (f"; {np.nanmin(grip):.0f}–{np.nanmax(grip):.0f} % of the backed-off hands still touch "
                 f"the object with all three fingers after the squeeze (pads along a flat side "
                 f"grip it further back)")
    if np.isfinite(rel).any():
        text += (f"; of the released ones (fewer than three fingers on) at most "
                 f"{np.nanmax(rel):.0f} % hold (target ≤ {CONTROL_TARGET:.0f} %)")
    return notes + [text + "."]
