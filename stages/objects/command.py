"""``fgs data fetch`` / ``fgs data list``: the demo objects."""

from __future__ import annotations

import click

from fgs.cliutil import config_options
from fgs.config import PipelineConfig


@click.group("data")
def command() -> None:
    """Fetch and list the demo objects (data/objects/)."""


@command.command("fetch")
@click.option("--force", is_flag=True, help="Fetch again even if the file exists.")
@click.argument("names", nargs=-1)
@config_options
def fetch(names: tuple[str, ...], force: bool, cfg: PipelineConfig) -> None:
    """Fetch every demo object (or only NAMES) into data/objects/."""
    from fgs.objects.fetch import fetch_all

    data_dir = cfg.resolve("data/objects")
    for name, path in fetch_all(data_dir, force=force, names=names).items():
        click.echo(f"{name:<12} {path}")


@command.command("list")
@config_options
def list_(cfg: PipelineConfig) -> None:
    """List the catalogue with each object's size."""
    from fgs.objects.fetch import bounds_summary

    for name, entry in cfg.objects.items():
        path = cfg.resolve(entry.path)
        if path.is_file():
            n, ext = bounds_summary(path)
            size = " x ".join(f"{e * entry.scale * 1000:.0f}" for e in ext)
            click.echo(f"{name:<12} {size} mm  ({n} vertices)  {entry.description}")
        else:
            click.echo(f"{name:<12} (missing: run `make data`)  {entry.description}")
