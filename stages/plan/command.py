"""``fgs plan hierarchy.h5 reach.h5 -o plans.h5``: grasp hypotheses by multilevel search."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv, output_option, progress_bar, record_option, recording


@click.command("plan")
@click.argument("hierarchy", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("reach", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--runs", type=int, default=None, help="Independent runs (default: plan.runs).")
@click.option("--method", type=click.Choice(["multilevel", "flat", "random"]), default=None,
              help="Search method (default: plan.method).")
@output_option()
@record_option
@config_options
def command(cfg, hierarchy: Path, reach: Path, runs: int | None, method: str | None,
            output: Path, record: Path | None) -> None:
    """Search the fingertip HIERARCHY for 3-finger grasps the hand of REACH can reach."""
    from fgs.plan.reserve import UNITS
    from fgs.registry import run_plan

    with recording(record, "fgs plan") as rec:
        ran = run_plan(cfg, hierarchy, reach, output, runs, method, bar=progress_bar)
        result, points = ran.record, ran.info["points"]
        if rec is not None:
            from fgs.viz.plan import log_plan

            log_plan(rec, result, points)
    echo_kv([
        ("written", str(output)),
        *_judged(result),
        ("method", result.method),
        ("units", result.units if result.searched == UNITS
         else f"{result.units} (with the reserve: no grasp of the units alone passes)"),
        ("levels", result.levels),
        ("runs", len(result.runs)),
        ("success rate", f"{100 * result.success_rate:.0f} %"),
        ("rounds (mean, successful runs)", f"{result.rounds_mean:.2f}"),
        ("time per round", f"{result.time_per_round_s:.3f} s"),
    ])


def _judged(result) -> list[tuple[str, str]]:
    """``[("hypotheses judged", "N (passed a, fit b, ...)")]`` from ``result.verdicts`` (none
    when no round recorded them)."""
    v = result.verdicts
    if not v:
        return []
    parts = ", ".join(f"{name} {n}" for name, n in v.items() if n)
    return [("hypotheses judged", f"{sum(v.values())} ({parts})")]
