"""``fgs export grasps.h5 -o grasps.json|grasps.npz``: grasps in a robot's conventions."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import check_output_path, echo_kv


@click.command("export")
@click.argument("grasps", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="File to write: .json (schema: fgs/export/grasp_export.schema.json) or .npz.")
@click.option("--pregrasp", "backoff", type=click.FloatRange(min=0.0), default=0.05,
              show_default=True, help="Pre-grasp distance (m) back along the palm's approach.")
@click.option("--stable-only", is_flag=True, help="Export only the stable grasps.")
@click.option("-v", "--verbose", count=True, help="Log progress (-v) or details (-vv).")
def command(grasps: Path, output: Path, backoff: float, stable_only: bool, verbose: int) -> None:
    """Write the realized grasp of every run of GRASPS as JSON (schema in fgs/export) or npz."""
    from fgs.export.pipeline import export_file
    from fgs.logsetup import configure

    configure(verbose)
    check_output_path(output)  # before any work, like the stages' -o
    export = export_file(grasps, output, backoff=backoff, stable_only=stable_only)
    echo_kv([
        ("grasps", len(export.grasps)),
        ("stable", sum(g.stable for g in export.grasps)),
        ("hold tested", sum(g.hold is not None for g in export.grasps)),
        ("written", output),
    ])
