"""Shared pieces of the thin click commands: config options, record option, error handling.

Only the CLI prints, draws progress bars and sets up rerun; the stage cores log.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from fgs.config import PipelineConfig, load_config
from fgs.logsetup import configure


def config_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Add ``--config``, ``--set`` and ``-v``; pass the loaded ``cfg`` to the command."""

    @click.option(
        "--config",
        "config_path",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="pipeline.yaml to use (default: ./pipeline.yaml, else the project's).",
    )
    @click.option(
        "--set",
        "overrides",
        multiple=True,
        metavar="SECTION.KEY=VALUE",
        help="Override one config value (repeatable), e.g. --set plan.maxiter=50.",
    )
    @click.option("-v", "--verbose", count=True, help="Log progress (-v) or details (-vv).")
    @functools.wraps(func)
    def wrapper(*args: Any, config_path: Path | None, overrides: tuple[str, ...],
                verbose: int, **kwargs: Any) -> Any:
        configure(verbose)
        cfg = load_config(config_path, overrides)
        return func(*args, cfg=cfg, **kwargs)

    return wrapper


def record_option(func: Callable[..., Any]) -> Callable[..., Any]:
    """Add ``--record FILE.rrd``: write a rerun recording of the stage."""
    return click.option(
        "--record",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="Write a rerun recording (.rrd) of this stage; open it with `rerun FILE`.",
    )(func)


def output_option(default: str | None = None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    return click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False, path_type=Path),
        required=default is None,
        default=default,
        help="Artifact to write (.h5).",
    )


@contextlib.contextmanager
def recording(path: Path | None, app_id: str) -> Iterator[Any]:
    """A rerun ``RecordingStream`` saving to ``path`` (``None`` when no recording is asked).

    rerun is imported only here, so a run without ``--record`` never loads it.
    """
    if path is None:
        yield None
        return
    import rerun as rr

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream(application_id=app_id)
    rec.save(str(tmp))
    ok = False
    try:
        yield rec
        rec.flush()
        ok = True
    finally:
        # Disconnecting closes the file sink; only a complete recording is renamed into place.
        rec.disconnect()
        if not ok:
            tmp.unlink(missing_ok=True)
    tmp.replace(path)
    click.echo(f"recording written: {path}", err=True)


def progress_bar(total: int, label: str) -> Any:
    """A progress bar on stderr for a registry run function's ``bar`` (fgs.registry)."""
    import sys

    return click.progressbar(length=total, label=label, file=sys.stderr)


def echo_kv(rows: list[tuple[str, Any]]) -> None:
    """Print a small aligned key/value table."""
    width = max((len(k) for k, _ in rows), default=0)
    for k, v in rows:
        click.echo(f"{k:<{width}}  {v}")


__all__ = ["config_options", "record_option", "output_option", "recording", "echo_kv", "progress_bar",
           "PipelineConfig"]
