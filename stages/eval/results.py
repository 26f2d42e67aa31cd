"""The record of one experiment: named tables of rows, raw numeric series and metadata.

A table is an ordered mapping ``column -> 1-D array`` (numbers or strings, one entry per row);
series are raw arrays of any shape (traces, per-run values) kept for re-analysis; ``meta`` is
JSON-able (runs, objects, durations, machine). No h5py here: ``fgs.artifacts.evalresults``
stores the record, :func:`write_csv` writes a table for spreadsheets.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

Table = dict[str, np.ndarray]


@dataclass(frozen=True)
class EvalResult:
    """experiment : name (``table``, ``tolerance``...); tables : name -> Table;
    series : name -> array; meta : JSON-able dict; seconds : wall time of the experiment, s."""

    experiment: str
    tables: dict[str, Table] = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0


def make_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> Table:
    """A Table from a list of row dicts (missing entries become NaN / empty strings)."""
    cols = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
    out: Table = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if any(isinstance(v, str) for v in vals):
            out[c] = np.array(["" if v is None else str(v) for v in vals], dtype=object)
        else:
            out[c] = np.array([np.nan if v is None else v for v in vals], dtype=float)
    return out


def table_rows(table: Table) -> list[dict[str, Any]]:
    """The inverse of :func:`make_table`: a list of row dicts."""
    n = len(next(iter(table.values()))) if table else 0
    return [{c: _py(v[i]) for c, v in table.items()} for i in range(n)]


def _py(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _fmt(v: Any) -> str:
    v = _py(v)
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return f"{v:.6g}"
    return str(v)


def write_csv(path: str | Path, table: Table) -> Path:
    """Write one table as CSV (header row, then one line per row); atomic."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(table))
        for row in table_rows(table):
            w.writerow([_fmt(v) for v in row.values()])
    tmp.replace(path)
    return path


def mean_std(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """(mean, std) ignoring NaN; (nan, nan) when empty."""
    a = np.asarray(values, float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std())
