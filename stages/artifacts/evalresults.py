"""The ``eval`` artifact: the raw results of one experiment of ``fgs eval`` (schema version 1).

Layout:

=============================  ===========  ===================================================
item                           shape/dtype  meaning
=============================  ===========  ===================================================
attr ``experiment``            str          ``table``, ``tolerance``, ``noisy``, ``partial``,
                                            ``curves`` or ``ablation``
attr ``seconds``               float        wall time of the experiment, s
attr ``meta``                  str          JSON: runs, objects, per-object timings, machine...
``/tables/<name>/<column>``    (rows,)      one dataset per column, in column order
                                            (attr ``columns`` of the group lists them); float64
                                            (NaN = not available) or UTF-8 strings
``/series/<name>``             any          raw arrays: per-run values, traces; names hold
                                            ``/`` (``bunny/r1/stable``), i.e. nested groups
=============================  ===========  ===================================================

Units follow the column names: ``*_s`` seconds, ``*_pct`` percent, ``*_m`` metres; counts and
the quality Q, residual R and objective Θ are unitless.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from fgs.artifacts.core import Provenance, attr_str, open_artifact, write_array, write_artifact
from fgs.eval.results import EvalResult

KIND = "eval"
SCHEMA_VERSION = 1
_STR = h5py.string_dtype("utf-8")


def write(path: str | Path, record: EvalResult, provenance: Provenance) -> Path:
    def fill(f: h5py.File) -> None:
        f.attrs["experiment"] = record.experiment
        f.attrs["seconds"] = float(record.seconds)
        f.attrs["meta"] = json.dumps(record.meta, sort_keys=True, default=float)
        tables = f.create_group("tables", track_order=True)
        for name, table in record.tables.items():
            g = tables.create_group(name, track_order=True)
            g.attrs["columns"] = json.dumps(list(table))
            for col, values in table.items():
                if values.dtype == object or values.dtype.kind in "US":
                    g.create_dataset(col, data=np.array([str(v) for v in values], dtype=_STR))
                else:
                    write_array(g, col, np.asarray(values, float))
        series = f.create_group("series", track_order=True)
        for name, arr in record.series.items():
            write_array(series, name, np.asarray(arr))

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def read(path: str | Path, check_fresh: bool = False) -> tuple[EvalResult, Provenance]:
    """Read an eval artifact. Freshness is not checked by default: a report on old results is
    still a report (its provenance says what it was computed from)."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        tables = {}
        for name, g in f["tables"].items():
            cols = json.loads(attr_str(g.attrs, "columns", "[]")) or list(g)
            table = {}
            for col in cols:
                ds = g[col]
                if h5py.check_string_dtype(ds.dtype) is not None:
                    table[col] = np.array(ds.asstr()[()], dtype=object)
                else:
                    table[col] = np.asarray(ds[()], float)
            tables[name] = table
        series: dict[str, np.ndarray] = {}

        def collect(name: str, obj) -> None:
            if isinstance(obj, h5py.Dataset):
                series[name] = np.asarray(obj[()])

        f["series"].visititems(collect)
        record = EvalResult(
            experiment=attr_str(f.attrs, "experiment"),
            tables=tables,
            series=series,
            meta=json.loads(attr_str(f.attrs, "meta", "{}")),
            seconds=float(f.attrs.get("seconds", 0.0)),
        )
    return record, prov


def summary(path: str | Path) -> dict:
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        return {
            "experiment": attr_str(f.attrs, "experiment"),
            "seconds": round(float(f.attrs.get("seconds", 0.0)), 1),
            "tables": {name: int(len(next(iter(g.values()))) if len(g) else 0)
                       for name, g in f["tables"].items()},
            "series": _count_datasets(f["series"]),
        }


def _count_datasets(group: h5py.Group) -> int:
    n = 0

    def count(_: str, obj) -> None:
        nonlocal n
        n += isinstance(obj, h5py.Dataset)

    group.visititems(count)
    return n
