"""The ``fgs`` command: one subcommand per stage, loaded lazily.

``fgs extract | hierarchy | reach | plan | realize | eval`` are the pipeline stages, ``fgs batch``
runs them over many objects;
``fgs inspect`` summarises any artifact, ``fgs hand`` works with hand descriptions and
``fgs data`` fetches the demo objects. Each subcommand lives in ``fgs.<stage>.command`` and is
imported only when it runs, so ``fgs --help`` stays fast.
"""

from __future__ import annotations

import importlib
import signal
import sys
import traceback
from typing import Any

import click

from fgs import __version__
from fgs.errors import INTERRUPTED, FgsError

#: subcommand -> (module, attribute, one-line help)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "extract": ("fgs.extract.command", "command", "Object -> fingertip units (fingertips.h5)."),
    "hierarchy": ("fgs.hierarchy.command", "command", "Fingertip units -> hierarchy (hierarchy.h5)."),
    "reach": ("fgs.reach.command", "command", "Hand -> sampled reachability manifold (reach.h5)."),
    "plan": ("fgs.plan.command", "command", "Hierarchy + reach -> grasp hypotheses (plans.h5)."),
    "realize": ("fgs.realize.command", "command", "Plans -> grasps executed in pybullet (grasps.h5)."),
    "eval": ("fgs.eval.command", "command", "Reproduce the paper's experiments."),
    "export": ("fgs.export.command", "command", "Grasps -> robot poses + URDF joints (.json/.npz)."),
    "render": ("fgs.render.command", "command", "Grasps -> PNG pictures of object and hand."),
    "batch": ("fgs.batch.command", "command", "Many objects through the pipeline on Dask."),
    "inspect": ("fgs.artifacts.command", "command", "Summarise any fgs artifact."),
    "hand": ("fgs.hand.command", "command", "Hand descriptions: write the URDF, show FK."),
    "data": ("fgs.objects.command", "command", "Fetch and list the demo objects."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attr, _ = COMMANDS[name]
        return getattr(importlib.import_module(module), attr)

    def format_commands(self, ctx: click.Context, formatter: Any) -> None:
        # Listing the help lines from COMMANDS keeps `fgs --help` from importing every stage.
        rows = [(name, help_) for name, (_, _, help_) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fgs")
def cli() -> None:
    """fgs: precision grasps for multi-fingered hands from object point clouds."""


#: Exit codes: 2 = bad input, 3 = no result (see fgs.errors), 4 = an internal error (a bug).
EXIT_INTERNAL = 4
EXIT_INTERRUPTED = 130


def _terminate(signum: int, frame: Any) -> None:
    # SIGTERM unwinds like Ctrl-C, so every temp file and folder is removed on the way out; the
    # flag survives a KeyboardInterrupt that library code swallows (no rename, exit 130).
    INTERRUPTED.set()
    raise KeyboardInterrupt


def _verbose(argv: list[str]) -> bool:
    return any(a in ("-v", "-vv", "--verbose") or (a.startswith("-v") and set(a[1:]) == {"v"})
               for a in argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point: one line and a documented exit code for every way a run can end.

    ``FgsError`` -> its code (2 bad input, 3 no result); Ctrl-C or SIGTERM -> 130 with temp files
    removed; any other exception is a bug: one line and exit 4, the trace under ``-v``.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    INTERRUPTED.clear()
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        for sig in previous:
            signal.signal(sig, _terminate)
    except ValueError:  # not the main thread (e.g. a test runner's worker): keep the defaults
        previous = {}
    try:
        cli.main(args=args, prog_name="fgs", standalone_mode=False)
        if INTERRUPTED.is_set():
            raise KeyboardInterrupt
    except FgsError as exc:
        click.echo(f"fgs: error: {exc}", err=True)
        return exc.exit_code
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo("fgs: interrupted", err=True)
        return EXIT_INTERRUPTED
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except Exception as exc:  # noqa: BLE001 - the last line of defence, by design
        if _verbose(args):
            traceback.print_exc(file=sys.stderr)
        text = " ".join(str(exc).split())[:300]
        click.echo(f"fgs: internal error: {exc.__class__.__name__}: {text} "
                   "(a bug; run with -v for the trace)", err=True)
        return EXIT_INTERNAL
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
