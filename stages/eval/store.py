"""Writing an experiment's outputs into DIR and building DIR/REPORT.md from what is there.

DIR/<experiment>.h5 (eval artifact), DIR/<experiment>.csv (its table; ``<experiment>_<table>.csv``
when there are several), DIR/<experiment>*.png (figures); ``make seeds``' tables in
DIR/seed-S/table.h5, combined into DIR/seeds.csv and a section of the report
(:mod:`fgs.eval.seeds`).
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


def _eval_dir(out_dir: Path) -> Path:
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise InputError(f"{out_dir} is not a directory (expected the -o DIR of `fgs eval`)")
    return out_dir


def _read_eval(path: Path) -> tuple[EvalResult, Provenance]:
    kind, _ = peek_kind(path)
    if kind != evalresults.KIND:
        raise ArtifactError(f"{path} is a '{kind}' artifact, expected an 'eval' artifact")
    return evalresults.read(path)


def load_seed_tables(out_dir: Path) -> dict[int, EvalResult]:
    """The Fig. 6 tables ``make seeds`` wrote into ``out_dir/seed-S/table.h5``, by the seed
    their provenance records (empty when there are none)."""
    found: dict[int, EvalResult] = {}
    for path in sorted(_eval_dir(out_dir).glob("seed-*/table.h5")):
        res, prov = _read_eval(path)
        if res.experiment != "table" or "table" not in res.tables:
            raise ArtifactError(f"{path} is an eval '{res.experiment}' result, expected the "
                                "Fig. 6 table")
        if prov.seed in found:
            raise InputError(f"{path}: a second table of seed {prov.seed} in {out_dir}")
        found[prov.seed] = res
    return found


def load_results(out_dir: Path, allow_empty: bool = False) -> dict[str, tuple[EvalResult,
                                                                               Provenance]]:
    out_dir = _eval_dir(out_dir)
    found = {}
    for name in ORDER:
        path = out_dir / f"{name}.h5"
        if not path.is_file():
            continue
        found[name] = _read_eval(path)
    if not found and not allow_empty:
        raise InputError(f"{out_dir} holds no eval results (expected table.h5, tolerance.h5, ...; "
                         "run `fgs eval EXPERIMENT -o DIR` first)")
    return found


def write_report_for(out_dir: Path, runtime_s: float | None = None) -> Path:
    from fgs.bench import machine

    seeds = load_seed_tables(out_dir)
    results = load_results(out_dir, allow_empty=bool(seeds))
    figures = {name: sorted(p.name for p in Path(out_dir).glob(f"{name}*.png"))
               for name in results}
    seed_rows = None
    if seeds:
        from fgs.eval.results import make_table, table_rows
        from fgs.eval.seeds import combine

        seed_rows = combine({s: table_rows(r.tables["table"]) for s, r in seeds.items()})
        write_csv(Path(out_dir) / "seeds.csv", make_table(seed_rows))
    text = build_report(Path(out_dir), results, machine(), figures, runtime_s,
                        seed_tables=(sorted(seeds), seed_rows) if seeds else None)
    return write_report(out_dir, text)
