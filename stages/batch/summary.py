"""The summary of one ``fgs batch``: one row per object and fingertip size.

Columns (:data:`COLUMNS`): ``object``, ``size``, ``status`` (``ok`` | ``failed``), ``units``
(fingertip units), ``stable_pct`` (realized runs that hold the object, %), ``rounds`` (mean
plan + realize rounds per run), ``time_s`` (compute time of the stages this batch ran for the
object, s; 0 when every artifact was fresh), ``peak_rss_mb`` (highest worker RSS during any of
its tasks, MiB), ``stages_run`` (stages executed, 0..4; fresh ones are skipped), ``error`` (the
one-line error of a failed object, else empty) and ``source`` (the object's name or file).
Missing figures are NaN. Written as CSV and as the ``batch`` HDF5 artifact (fgs.artifacts.batch).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

COLUMNS = ("object", "size", "status", "units", "stable_pct", "rounds", "time_s", "peak_rss_mb",
           "stages_run", "error", "source")
TEXT = ("object", "size", "status", "error", "source")


@dataclass(frozen=True)
class BatchSummary:
    """rows : dicts with :data:`COLUMNS`; meta : batch-wide figures (workers, wall time, reach)."""

    rows: tuple[dict[str, Any], ...]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "ok"]

    @property
    def stages_run(self) -> int:
        """Stage executions of this batch, the shared reach set included."""
        return int(sum(r["stages_run"] for r in self.rows)) + int(self.meta.get("reach_ran", 0))

    def column(self, name: str) -> np.ndarray:
        values = [r[name] for r in self.rows]
        if name in TEXT:
            return np.array([str(v) for v in values], dtype=object)
        return np.array(values, dtype=float)


def row(obj: str, size: str, source: str, records: list[dict[str, Any]], error: str = "") -> dict:
    """A summary row from an object's stage records (fgs.batch.tasks) or a scheduling error."""
    stats: dict[str, Any] = {}
    for r in records:
        stats.update(r["stats"])
    error = error or next((r["error"] for r in records if r["error"]), "")
    stable = stats.get("stable_rate")
    return {
        "object": obj, "size": size, "status": "failed" if error else "ok",
        "units": float(stats.get("units", math.nan)),
        "stable_pct": 100.0 * stable if stable is not None else math.nan,
        "rounds": float(stats.get("rounds_mean", math.nan)),
        "time_s": float(sum(r["time_s"] for r in records)),
        "peak_rss_mb": max((r["peak_rss"] for r in records), default=0) / 2**20 or math.nan,
        "stages_run": int(sum(r["ran"] for r in records)),
        "error": error, "source": source,
    }


def write_csv(path: Path, summary: BatchSummary) -> Path:
    """The summary as CSV (floats with 4 significant digits, NaN as empty), written atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in summary.rows:
            w.writerow([_cell(r[c]) for c in COLUMNS])
    tmp.replace(path)
    return path


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.4g}"
    return str(v)
