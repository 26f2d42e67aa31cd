"""Writing an experiment's outputs into DIR and building DIR/REPORT.md from what is there.

DIR/<experiment>.h5 (eval artifact), DIR/<experiment>.csv (its table; ``<experiment>_<table>.csv``
when there are several), DIR/<experiment>*.png (figures).
"""

from __future__ import annotations

import logging
from pathlib import Path

from fgs.artifacts import evalresults
from fgs.artifacts.core import Provenance, peek_kind
from fgs.errors import ArtifactError, InputError
from fgs.eval.plots import PLOTS
from fgs.eval.report import ORDER, build_report, write_report
from fgs.eval.results import EvalResult, write_csv

log = logging.getLogger(__name__)


def save_result(out_dir: Path, result: EvalResult, provenance: Provenance) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = result.experiment
    paths = [evalresults.write(out_dir / f"{name}.h5", result, provenance)]
    for tname, table in result.tables.items():
        fname = f"{name}.csv" if len(result.tables) == 1 else f"{name}_{tname}.csv"
        paths.append(write_csv(out_dir / fname, table))
    try:
        paths += PLOTS[name](result, out_dir) if name in PLOTS else []
    except (ValueError, KeyError, IndexError) as exc:  # a figure must not lose the results
        log.warning("%s: figure not drawn (%s)", name, exc)
    return paths


def load_results(out_dir: Path) -> dict[str, tuple[EvalResult, Provenance]]:
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise InputError(f"{out_dir} is not a directory (expected the -o DIR of `fgs eval`)")
    found = {}
    for name in ORDER:
        path = out_dir / f"{name}.h5"
        if not path.is_file():
            continue
        kind, _ = peek_kind(path)
        if kind != evalresults.KIND:
            raise ArtifactError(f"{path} is a '{kind}' artifact, expected an 'eval' artifact")
        found[name] = evalresults.read(path)
    if not found:
        raise InputError(f"{out_dir} holds no eval results (expected table.h5, tolerance.h5, ...; "
                         "run `fgs eval EXPERIMENT -o DIR` first)")
    return found


def write_report_for(out_dir: Path, runtime_s: float | None = None) -> Path:
    from fgs.bench import machine

    results = load_results(out_dir)
    figures = {name: sorted(p.name for p in Path(out_dir).glob(f"{name}*.png"))
               for name in results}
    text = build_report(Path(out_dir), results, machine(), figures, runtime_s)
    return write_report(out_dir, text)
