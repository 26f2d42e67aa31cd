"""``fgs realize plans.h5 -o grasps.h5``: execute planned grasps with the hand in pybullet."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from fgs.cliutil import config_options, echo_kv, output_option, progress_bar, record_option, recording


@click.command("realize")
@click.argument("plans", type=click.Path(dir_okay=False, path_type=Path))
@output_option()
@click.option("--object", "object_spec", default=None, metavar="NAME",
              help="Catalogue object to realize on (default: the plan's object).")
@click.option("--mesh", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Mesh file of the planned object (must be the same file content).")
@click.option("--hand", default=None, help="Hand name or .yaml (default: reach.hand).")
@click.option("--runs", type=click.IntRange(min=1), default=None,
              help="Realize only the first N runs.")
@click.option("--hold", is_flag=True,
              help="Also run the dynamic hold test on every stable grasp (the hold section).")
@record_option
@config_options
def command(plans: Path, output: Path, object_spec: str | None, mesh: Path | None,
            hand: str | None, runs: int | None, hold: bool, record: Path | None, cfg) -> None:
    """Realize every run of PLANS on the true object mesh (docs/CONVENTIONS.md §7) and write grasps.h5."""
    from fgs.artifacts import grasps as artifact
    from fgs.registry import run_realize

    with recording(record, "fgs realize") as rec:
        ran = run_realize(cfg, plans, output, object_spec, mesh, hand, runs, bar=progress_bar,
                          hold=hold)
        grasps, job = ran.record, ran.info["job"]
        if rec is not None:
            from fgs.viz.realize import log_grasps

            log_grasps(rec, job.hand, grasps, job.geometry.vertices, job.geometry.faces)
    s = artifact.summary(output)
    echo_kv([
        ("object", s["object"]),
        ("runs", s["runs"]),
        ("contacts", s["contact_model"]),
        ("stable", f"{100 * s['stable_rate']:.0f} %"),
        *([("stable, models", f"point contacts {100 * s['stable_rate_point']:.0f} %, line "
                              f"contacts {100 * s['stable_rate_line']:.0f} %")]
          if np.isfinite(s["stable_rate_line"]) else []),
        ("distinct stable", s["distinct_stable"]),
        *([("hold", f"{100 * s['hold_rate']:.0f} % of {s['hold_tested']} stable ("
                    + ", ".join(f"{d} {100 * v:.0f}" for d, v in s["hold_directions"].items())
                    + ")")] if s.get("hold_tested") else []),
        ("realized", f"{100 * s['realized_rate']:.0f} %"),
        ("rounds", f"{s['rounds_mean']:.2f} (plan + realize)"),
        ("time/round", f"{s['time_per_round_s']:.3f} s"),
        ("realize/attempt", f"{s['realize_time_per_attempt_s']:.3f} s"),
        ("failures", ", ".join(f"{k} {v}" for k, v in s["failure_reasons"].items()) or "none"),
        ("written", output),
    ])
