"""``fgs hierarchy fingertips.h5 -o hierarchy.h5``: the fingertip hierarchy (docs/CONVENTIONS.md §3)."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv, output_option, record_option, recording


@click.command("hierarchy")
@click.argument("fingertips_path", metavar="FINGERTIPS.h5", type=click.Path(path_type=Path))
@output_option()
@record_option
@config_options
def command(fingertips_path: Path, output: Path, record: Path | None, cfg) -> None:
    """Cluster the fingertip units of FINGERTIPS.h5 into a hierarchy."""
    from fgs.registry import run_hierarchy

    with recording(record, "fgs hierarchy") as rec:
        ran = run_hierarchy(cfg, fingertips_path, output)
        tree, space, ft_prov = ran.record, ran.info["space"], ran.info["fingertips_provenance"]
        if rec is not None:
            from fgs.viz.hierarchy import log_hierarchy

            log_hierarchy(rec, tree, space.points, space.radius)
    echo_kv([
        ("object", ft_prov.object.get("name", "?")),
        ("units", tree.n_units),
        ("level sizes", " > ".join(map(str, tree.level_sizes))),
        ("linkage", f"{tree.method}, alpha = {tree.alpha:g}"),
        *([("with reserve", f"{tree.widened.n_units} units: "
            + " > ".join(map(str, tree.widened.level_sizes)))] if tree.widened else []),
        ("written", output),
    ])
