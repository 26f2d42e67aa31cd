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
    from fgs.artifacts import hierarchy as hierarchy_art
    from fgs.artifacts import plans as artifact
    from fgs.artifacts import reach as reach_art
    from fgs.artifacts.core import InputRef, Provenance
    from fgs.config import replace_section
    from fgs.errors import InputError, NoResultError
    from fgs.hand import load_hand
    from fgs.plan.checks import FinalCheck
    from fgs.plan.core import make_space, plan
    from fgs.reach.query import ReachIndex

    cfg = replace_section(cfg, "plan", runs=runs, method=method)
    pc = cfg.plan
    tree, h_prov = hierarchy_art.read(hierarchy)
    if tree.n_units < 3:
        # A valid hierarchy that supports no 3-finger grasp: no result, not bad input.
        raise NoResultError(f"{hierarchy} has {tree.n_units} fingertip unit(s); a 3-finger grasp "
                            "needs at least 3 (re-run `fgs extract` with a smaller fingertip)")
    points, _ = hierarchy_art.read_cloud(hierarchy)
    reach_set, r_prov = reach_art.read(reach)
    hand_ref = r_prov.input("hand")
    hand_spec = hand_ref.path if hand_ref is not None and Path(hand_ref.path).is_file() \
        else reach_set.hand
    try:
        hand = load_hand(hand_spec)
    except FileNotFoundError:
        raise InputError(f"{reach}: its hand {hand_spec!r} cannot be found") from None
    space = make_space(tree, ReachIndex(reach_set), pc, cfg.quality)
    check = FinalCheck.from_config(reach_set, hand, points, pc)
    with progress_bar(pc.runs, f"plan {pc.method}") as bar:
        result = plan(space, check, pc, cfg.seed, progress=bar.update)
    prov = Provenance(
        stage="plan",
        config={"plan": cfg.section("plan"), "quality": cfg.section("quality")},
        seed=cfg.seed,
        inputs=(InputRef.of("hierarchy", hierarchy), InputRef.of("reach", reach)),
        object=dict(h_prov.object),
    )
    with recording(record, "fgs plan") as rec:
        if rec is not None:
            from fgs.viz.plan import log_plan

            log_plan(rec, result, points)
        artifact.write(output, result, prov)
    echo_kv([
        ("written", str(output)),
        ("method", result.method),
        ("units", result.units),
        ("levels", result.levels),
        ("runs", len(result.runs)),
        ("success rate", f"{100 * result.success_rate:.0f} %"),
        ("rounds (mean, successful runs)", f"{result.rounds_mean:.2f}"),
        ("time per round", f"{result.time_per_round_s:.3f} s"),
    ])
