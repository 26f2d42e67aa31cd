"""``fgs hierarchy fingertips.h5 -o hierarchy.h5``: the fingertip hierarchy (docs/CONVENTIONS.md §3)."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import (
    config_options,
    echo_kv,
    output_option,
    record_option,
    recording,
)


@click.command("hierarchy")
@click.argument("fingertips_path", metavar="FINGERTIPS.h5", type=click.Path(path_type=Path))
@output_option()
@record_option
@config_options
def command(fingertips_path: Path, output: Path, record: Path | None, cfg) -> None:
    """Cluster the fingertip units of FINGERTIPS.h5 into a hierarchy."""
    from fgs.artifacts import fingertips
    from fgs.artifacts import hierarchy as artifact
    from fgs.artifacts.core import InputRef, Provenance
    from fgs.hierarchy.core import build_hierarchy

    space, ft_prov = fingertips.read(fingertips_path)
    tree = build_hierarchy(space.unit_positions, space.unit_normals, space.centroid,
                           space.object_radius, cfg.hierarchy)
    label = fingertips.fingertip_name(fingertips_path)
    provenance = Provenance(
        stage="hierarchy",
        config={"hierarchy": cfg.section("hierarchy")},
        seed=-1,
        inputs=(InputRef.of("fingertips", fingertips_path),),
        object=dict(ft_prov.object),
    )
    with recording(record, "fgs hierarchy") as rec:
        if rec is not None:
            from fgs.viz.hierarchy import log_hierarchy

            log_hierarchy(rec, tree, space.points, space.radius)
        artifact.write(output, tree, provenance, (space.points, space.normals), space.radius, label)
    echo_kv([
        ("object", ft_prov.object.get("name", "?")),
        ("units", tree.n_units),
        ("level sizes", " > ".join(map(str, tree.level_sizes))),
        ("linkage", f"{tree.method}, alpha = {tree.alpha:g}"),
        ("written", output),
    ])
