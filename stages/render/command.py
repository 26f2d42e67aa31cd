"""``fgs render grasps.h5 -o DIR``: a PNG of the object and the hand at each chosen grasp."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import check_output_path, echo_kv


@click.command("render")
@click.argument("grasps", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory for the PNGs (run<i>.png).")
@click.option("--all", "all_runs", is_flag=True, help="Also the realized grasps that are not stable.")
@click.option("--distinct", is_flag=True, help="One picture per distinct grasp (identical runs once).")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="At most N pictures.")
@click.option("--mesh", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="The object's mesh (default: the file named in the grasps' provenance).")
@click.option("--panel", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also one PNG with all pictures side by side.")
@click.option("-v", "--verbose", count=True, help="Log progress (-v) or details (-vv).")
def command(grasps: Path, output: Path, all_runs: bool, distinct: bool, limit: int | None, mesh: Path | None,
            panel: Path | None, verbose: int) -> None:
    """Render each chosen grasp of GRASPS (headless, CPU): synthesized contacts as red rings,
    realized contacts as green discs."""
    from fgs.logsetup import configure
    from fgs.render import pipeline

    configure(verbose)
    if panel is not None:
        check_output_path(panel, "panel")  # before any rendering
    paths = pipeline.render_file(grasps, output, stable_only=not all_runs, limit=limit, mesh=mesh,
                                   distinct=distinct)
    rows = [("pictures", len(paths)), ("written", output)]
    if panel is not None and paths:
        rows.append(("panel", pipeline.panel(paths, panel)))
    echo_kv(rows)
