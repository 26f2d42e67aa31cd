"""``REPORT.md``: every experiment's table beside the paper's numbers, figures, set-up, discussion.

Built only from the eval artifacts found in a directory (``<experiment>.h5``), so it can be
regenerated at any time (``fgs eval report DIR``). Every sentence of the discussion that depends on
a number is computed from the results here; nothing about the outcome is written in advance.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path
from typing import Any

import yaml

from fgs.eval.results import EvalResult
from fgs.eval.sections import (
    ablation_section,
    curves_section,
    scanned_section,
    table_section,
    tolerance_section,
)

ORDER = ("table", "tolerance", "noisy", "partial", "curves", "ablation", "hold")
TITLES = {
    "table": "Fig. 6 — statistics on the six objects",
    "tolerance": "Fig. 9 — positioning-error tolerance",
    "noisy": "Fig. 11 — noisy (scanned) data",
    "partial": "Fig. 12 — partially observed data (one view)",
    "curves": "Fig. 13 — optimization records of one run",
    "ablation": "Ablation — what the hierarchy buys",
    "hold": "Beyond the paper — do the stable grasps hold? (dynamic hold test)",
}


def _sampling_note(results: dict) -> str:
    runs = [r.meta.get("runs") for k, (r, _) in results.items()
            if k != "curves" and isinstance(r.meta.get("runs"), int)]
    if not runs:
        return ""
    n = min(runs)
    return (f"; with {n} runs a stable share carries a binomial standard error of up to "
            f"{50.0 / math.sqrt(n):.0f} points")


def _config_block(results: dict[str, tuple[EvalResult, Any]]) -> str:
    for _, prov in results.values():
        if prov.config:
            cfg = {k: v for k, v in prov.config.items() if k != "experiment"}
            text = yaml.safe_dump(json.loads(json.dumps(cfg)), sort_keys=False,
                                  default_flow_style=None, width=100)
            return "```yaml\n" + text + "```"
    return "(no configuration recorded)"


def build_report(out_dir: Path, results: dict[str, tuple[EvalResult, Any]],
                 machine: dict, figures: dict[str, list[str]], runtime_s: float | None = None,
                 seed_tables: tuple[list[int], list[dict]] | None = None) -> str:
    """The markdown text. ``results``: experiment -> (EvalResult, Provenance); ``seed_tables``:
    ``(seeds, rows)`` of :func:`fgs.eval.seeds.combine` over ``make seeds``' tables."""
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    seeds = sorted({prov.seed for _, prov in results.values()})
    total = runtime_s if runtime_s is not None else sum(r.seconds for r, _ in results.values())
    lines = [
        "# fgs: reproduction of Hang, Stork & Kragic (IROS 2014), §V",
        "",
        f"Generated {now} by `fgs eval report` from the eval artifacts in this directory.",
        "",
        f"- machine: {machine.get('cpu', '?')}, {machine.get('cores', '?')} cores, Python "
        f"{machine.get('python', '?')}",
        f"- seed: {', '.join(map(str, seeds)) or '—'}"
        + (f" (the several-seed section: {', '.join(map(str, seed_tables[0]))})"
           if seed_tables else ""),
        *([f"- runtime of the experiments: {total / 60:.1f} min "
           + "(" + ", ".join(f"{k} {r.seconds / 60:.1f} min" for k, (r, _) in results.items())
           + ")",
           "- runs per object, size and method: "
           + ", ".join(f"{k} {r.meta.get('runs', '?')}" for k, (r, _) in results.items())
           + " (the paper: 100)" + _sampling_note(results)] if results else []),
        "",
        "Numbers marked — are not reported (or not readable in our copy of the paper).",
        "",
    ]
    table_res = results.get("table", (None, None))[0]
    for exp in ORDER:
        if exp not in results:
            continue
        res = results[exp][0]
        if exp == "table":
            body, notes = table_section(res)
        elif exp == "tolerance":
            body, notes = tolerance_section(res)
        elif exp in ("noisy", "partial"):
            body, notes = scanned_section(res, table_res)
        elif exp == "curves":
            body, notes = curves_section(res)
        elif exp == "hold":
            from fgs.eval.holdreport import hold_section

            body, notes = hold_section(res)
        else:
            body, notes = ablation_section(res)
        title = TITLES[exp]
        if exp == "partial" and res.meta.get("views", 1) > 1:
            title = (f"Fig. 12 — partially observed data (one view, then up to "
                     f"{res.meta['views']} views)")
        lines += [f"## {title}", "", body, ""]
        for fig in figures.get(exp, []):
            lines += [f"![{exp}]({fig})", ""]
        if notes:
            lines += ["Discussion:", ""] + [f"- {n}" for n in notes] + [""]
        names = list(res.tables)
        csvs = [f"`{exp}.csv`"] if len(names) == 1 else [f"`{exp}_{t}.csv`" for t in names]
        lines += [f"Raw results: `{exp}.h5`, tables: {', '.join(csvs)}.", ""]
    if seed_tables is not None:
        from fgs.eval.seeds import seeds_section

        body, notes = seeds_section(seed_tables[1], seed_tables[0])
        lines += ["## Fig. 6 at several seeds", "", body, "", "Discussion:", ""]
        lines += [f"- {n}" for n in notes] + ["", "Tables: `seed-S/table.h5`, combined: "
                                              "`seeds.csv`.", ""]
    missing = [e for e in ORDER if e not in results]
    if missing:
        lines += [f"Not run: {', '.join(missing)}.", ""]
    lines += ["## Configuration", "", _config_block(results), ""]
    return "\n".join(lines)


def write_report(out_dir: Path, text: str) -> Path:
    path = Path(out_dir) / "REPORT.md"
    tmp = path.with_name(".REPORT.md.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
