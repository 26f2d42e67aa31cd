"""Shared pieces of the thin click commands: config options, record option, error handling.

Only the CLI prints, draws progress bars and sets up rerun; the stage cores log.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from fgs.config import PipelineConfig, load_config
from fgs.errors import INTERRUPTED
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


def _checked(what: str) -> Callable[[Any, Any, Path | None], Path | None]:
    def callback(ctx: Any, param: Any, value: Path | None) -> Path | None:
        if value is not None:
            check_output_path(value, what)
        return value

    return callback


def record_option(func: Callable[..., Any]) -> Callable[..., Any]:
    """Add ``--record FILE.rrd``: write a rerun recording of the stage."""
    return click.option(
        "--record",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        callback=_checked("recording"),
        help="Write a rerun recording (.rrd) of this stage; open it with `rerun FILE`.",
    )(func)


def output_option(default: str | None = None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    return click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False, path_type=Path),
        required=default is None,
        default=default,
        callback=_checked("output"),
        help="Artifact to write (.h5).",
    )


class _NoBar:
    def update(self, n: int, current_item: Any = None) -> None:
        pass


@contextlib.contextmanager
def progress_bar(length: int, label: str, **options: Any) -> Iterator[Any]:
    """A click progress bar on stderr when it is a terminal; silent otherwise (also the ``bar``
    a registry run function takes, :mod:`fgs.registry`).

    click prints the label once on a non-terminal, which leaves a stray line in logs and pipes.
    """
    if not sys.stderr.isatty():
        yield _NoBar()
        return
    with click.progressbar(length=length, label=label, file=sys.stderr, **options) as bar:
        yield bar


def check_output_path(path: Path, what: str = "output") -> None:
    """Refuse, before any work, an output that cannot be written: a directory, under a file."""
    from fgs.errors import InputError

    if any(len(part.encode()) > 255 for part in path.parts):
        raise InputError(f"{what} {str(path)[:40]}...: a file or folder name longer than 255 bytes")
    try:
        if path.is_dir():
            raise InputError(f"{what} {path} is a directory (expected a file path)")
        for parent in path.absolute().parents:
            if parent.exists():
                if not parent.is_dir():
                    raise InputError(f"{what} {path}: {parent} is not a directory")
                if not os.access(parent, os.W_OK | os.X_OK):
                    raise InputError(f"{what} {path}: {parent} is not writable")
                break
    except OSError as exc:
        raise InputError(f"{what} {str(path)[:60]} cannot be written ({exc.strerror})") from None


@contextlib.contextmanager
def recording(path: Path | None, app_id: str) -> Iterator[Any]:
    """A rerun ``RecordingStream`` saving to a temporary file next to ``path``.

    Write the artifact inside the ``with`` block: the recording is renamed into place only after
    the block (and so the artifact) completed, and removed if anything failed; no ``--record``
    path that cannot be written fails after the artifact exists. ``None`` when no recording is
    asked. rerun is imported only here, so a run without ``--record`` never loads it.
    """
    if path is None:
        yield None
        return
    import rerun as rr

    from fgs.errors import InputError

    check_output_path(path, "recording")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"recording {path} cannot be written ({exc.strerror})") from None
    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream(application_id=app_id)
    ok = False
    try:
        rec.save(str(tmp))
        yield rec
        rec.flush()
        ok = True
    finally:
        # Disconnecting closes the file sink; only a complete recording is renamed into place.
        rec.disconnect()
        if not ok or INTERRUPTED.is_set():
            tmp.unlink(missing_ok=True)
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt
    tmp.replace(path)
    click.echo(f"recording written: {path}")


def echo_kv(rows: list[tuple[str, Any]]) -> None:
    """Print a small aligned key/value table."""
    width = max((len(k) for k, _ in rows), default=0)
    for k, v in rows:
        click.echo(f"{k:<{width}}  {v}")


__all__ = ["config_options", "record_option", "output_option", "recording", "echo_kv",
           "progress_bar", "check_output_path",
           "PipelineConfig"]
