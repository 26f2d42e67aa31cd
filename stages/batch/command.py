"""``fgs batch OBJECTS... -o DIR``: the whole pipeline over many objects on Dask."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv
from fgs.errors import NoResultError


@click.command("batch")
@click.argument("objects", nargs=-1, required=True, metavar="OBJECTS...")
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory of the artifacts and the summary (DIR/<object>/<size>/...).")
@click.option("--sizes", default=None, metavar="r1,r2",
              help="Fingertip sizes, comma-separated (default: batch.sizes).")
@click.option("--runs", type=click.IntRange(min=1), default=None,
              help="Plan runs per object and size (default: plan.runs).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of the embedded LocalCluster (default: batch.workers).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Use an existing Dask cluster, e.g. tcp://host:8786, instead of a local one.")
@config_options
def command(objects: tuple[str, ...], output: Path, sizes: str | None, runs: int | None,
            workers: int | None, scheduler: str | None, cfg) -> None:
    """Run extract -> hierarchy -> plan -> realize for every object in OBJECTS (catalogue names,
    mesh/cloud/.urdf files, directories, globs) as Dask tasks; fresh artifacts are skipped.

    A failed object is a row of DIR/summary.csv with its error; the exit code is 0 unless every
    object failed (3)."""
    from fgs.batch.objects import expand_objects
    from fgs.batch.runner import open_client, run_batch
    from fgs.config import replace_section

    if workers is not None and scheduler is not None:
        raise click.UsageError("give either --workers or --scheduler, not both")
    cfg = replace_section(cfg, "plan", runs=runs)
    size_list = tuple(s.strip() for s in sizes.split(",") if s.strip()) if sizes else None
    for s in size_list or cfg.batch.sizes:
        cfg.fingertip_radius(s)
    items = expand_objects(cfg, objects)
    if not items:
        raise click.UsageError("OBJECTS named no object files")
    n = len(items) * len(size_list or cfg.batch.sizes)
    with open_client(cfg, workers, scheduler) as client, \
            click.progressbar(length=n, label="batch", file=sys.stderr,
                              item_show_func=lambda s: s) as bar:
        seen = [0]

        def progress(done: int, failed: int, total: int, label: str) -> None:
            bar.label = f"batch ({failed} failed)" if failed else "batch"
            bar.update(done - seen[0], f"{label}")
            seen[0] = done

        summary = run_batch(client, cfg, items, output, size_list, progress)
    m = summary.meta
    echo_kv([
        ("objects", f"{len(summary.rows)} ({len(summary.failed)} failed)"),
        ("workers", m["workers"]),
        ("stages run", f"{summary.stages_run} (fresh artifacts skipped)"),
        ("wall time", f"{m['wall_s']:.1f} s"),
        ("summary", f"{output / 'summary.csv'}, {output / 'summary.h5'}"),
    ])
    for r in summary.failed:
        click.echo(f"failed: {r['object']} {r['size']}: {r['error']}", err=True)
    if len(summary.failed) == len(summary.rows):
        raise NoResultError(f"every object failed; see {output / 'summary.csv'}")
