"""The ``batch`` artifact: the summary table of one ``fgs batch`` (schema version 1).

Layout:

====================  ===========  ==============================================================
item                  shape/dtype  meaning
====================  ===========  ==============================================================
attr ``columns``      str          JSON list of the column names, in order
attr ``meta``         str          JSON: workers, scheduler, wall time, reach set, stage counts
``/<column>``         (rows,)      one dataset per column of fgs.batch.summary.COLUMNS: float64
                                   (NaN = not available) or UTF-8 strings
====================  ===========  ==============================================================
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from fgs.artifacts.core import Provenance, open_artifact, read_array, write_array, write_artifact
from fgs.batch.summary import COLUMNS, TEXT, BatchSummary

KIND = "batch"
SCHEMA_VERSION = 1
_STR = h5py.string_dtype("utf-8")


def write(path: str | Path, record: BatchSummary, provenance: Provenance) -> Path:
    def fill(f: h5py.File) -> None:
        f.attrs["columns"] = json.dumps(list(COLUMNS))
        f.attrs["meta"] = json.dumps(record.meta, sort_keys=True, default=str)
        for col in COLUMNS:
            values = record.column(col)
            if col in TEXT:
                f.create_dataset(col, data=np.array(list(values), dtype=_STR))
            else:
                write_array(f, col, values)

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def read(path: str | Path, check_fresh: bool = False) -> tuple[BatchSummary, Provenance]:
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        cols = {}
        for col in COLUMNS:
            arr = read_array(f, col)
            cols[col] = [v.decode() if isinstance(v, bytes) else v for v in arr.tolist()]
        n = len(cols[COLUMNS[0]])
        rows = tuple({c: cols[c][i] for c in COLUMNS} for i in range(n))
        meta = json.loads(f.attrs["meta"])
    return BatchSummary(rows, meta), prov


def summary(path: str | Path) -> dict:
    s, _ = read(path)
    return {"objects": len(s.rows), "failed": len(s.failed), "stages_run": s.stages_run,
            "wall_s": s.meta.get("wall_s"), "workers": s.meta.get("workers")}
