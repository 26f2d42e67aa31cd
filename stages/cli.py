"""The ``fgs`` command: one subcommand per stage, loaded lazily.

``fgs extract | hierarchy | reach | plan | realize | eval`` are the pipeline stages;
``fgs inspect`` summarises any artifact, ``fgs hand`` works with hand descriptions and
``fgs data`` fetches the demo objects. Each subcommand lives in ``fgs.<stage>.command`` and is
imported only when it runs, so ``fgs --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import click

from fgs import __version__
from fgs.errors import FgsError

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


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the CLI and turns FgsError into one line and a non-zero exit."""
    try:
        cli.main(args=argv, prog_name="fgs", standalone_mode=False)
    except FgsError as exc:
        click.echo(f"fgs: error: {exc}", err=True)
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("fgs: aborted", err=True)
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
