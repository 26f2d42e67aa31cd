"""``fgs reach``: sample the hand's reachability manifold into reach.h5."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv, output_option, progress_bar, record_option, recording


@click.command("reach")
@click.option("--hand", default=None, help="Hand name in data/hands/ or a .yaml path "
              "(default: reach.hand).")
@click.option("--samples", type=int, default=None, help="Postures K to keep (default: "
              "reach.samples).")
@output_option()
@record_option
@config_options
def command(cfg, hand: str | None, samples: int | None, output: Path,
            record: Path | None) -> None:
    """Sample postures of the hand whose pads face each other; write their codes (reach.h5)."""
    from fgs.registry import run_reach

    with recording(record, "fgs reach") as rec:
        ran = run_reach(cfg, output, hand, samples, bar=progress_bar)
        result, model = ran.record, ran.info["hand"]
        if rec is not None:
            from fgs.viz.reach import log_reach

            log_reach(rec, model, result)
    echo_kv([
        ("written", str(output)),
        ("hand", model.name),
        ("samples", result.n_samples),
        ("drawn", result.drawn),
        ("acceptance rate", f"{result.acceptance_rate:.3f}"),
        ("rejected", ", ".join(f"{k} {v}" for k, v in result.rejected.items())),
    ])
