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
    from fgs.artifacts import reach as artifact
    from fgs.artifacts.core import InputRef, Provenance
    from fgs.config import replace_section
    from fgs.hand.model import hand_path, load_hand
    from fgs.reach.core import build_reach_set
    from fgs.rng import run_rng

    cfg = replace_section(cfg, "reach", hand=hand, samples=samples)
    rc = cfg.reach
    spec = rc.hand
    if hand is None and Path(spec).suffix in (".yaml", ".yml"):
        spec = str(cfg.resolve(spec))  # a path in pipeline.yaml is relative to that file
    path = hand_path(spec)
    model = load_hand(path)
    rng = run_rng(cfg.seed, "reach", 0)
    with progress_bar(rc.samples, f"reach {model.name}") as bar:
        result = build_reach_set(model, rc, rng, progress=bar.update)
    prov = Provenance(stage="reach", config={"reach": cfg.section("reach")}, seed=cfg.seed,
                      inputs=(InputRef.of("hand", path),))
    with recording(record, "fgs reach") as rec:
        if rec is not None:
            from fgs.viz.reach import log_reach

            log_reach(rec, model, result)
        artifact.write(output, result, prov)
    echo_kv([
        ("written", str(output)),
        ("hand", model.name),
        ("samples", result.n_samples),
        ("drawn", result.drawn),
        ("acceptance rate", f"{result.acceptance_rate:.3f}"),
        ("rejected", ", ".join(f"{k} {v}" for k, v in result.rejected.items())),
    ])
