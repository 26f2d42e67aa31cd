"""``fgs eval EXPERIMENT [--runs N] -o DIR``: the paper's experiments; ``fgs eval report DIR``;
``fgs eval scan OBJECT -o FILE``: a virtual depth-sensor scan as a cloud file, scan artifact
or depth images; ``fgs eval partial --views N``: Fig. 12 with up to N views per run.

Experiments: table (Fig. 6), tolerance (Fig. 9), noisy (Fig. 11), partial (Fig. 12), curves
(Fig. 13), ablation, and all (every one, then REPORT.md). Each writes ``DIR/<experiment>.h5``
(kind ``eval``), ``DIR/<experiment>.csv`` and PNG figures.
"""

from __future__ import annotations

import time
from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv, progress_bar

NAMES = ("table", "tolerance", "noisy", "partial", "curves", "ablation")


def _dir_option(func):
    return click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False, path_type=Path),
                        default=Path("artifacts/report"), show_default=True,
                        help="Directory for the results (.h5, .csv, .png, REPORT.md).")(func)


def _runs_option(func):
    return click.option("--runs", type=click.IntRange(min=1, max=100_000), default=None,
                        help="Runs per object and size (default: the eval section of the config).")(func)


def _run_experiments(names: tuple[str, ...], runs: int | None, out_dir: Path, cfg) -> dict:
    from fgs.eval.pipeline import EvalPipeline

    pipe = EvalPipeline(cfg, out_dir)
    try:
        return _run_all(pipe, names, runs, out_dir, cfg)
    finally:
        pipe.close()


def _run_all(pipe, names: tuple[str, ...], runs: int | None, out_dir: Path, cfg) -> dict:
    from fgs.eval import experiments
    from fgs.eval.store import save_result

    done = {}
    for name in names:
        n = runs if runs is not None else experiments.default_runs(cfg, name)
        total = experiments.work_units(cfg, name, n)
        with progress_bar(total, f"{name:<9}", show_pos=True, item_show_func=lambda s: s) as bar:
            def tick(label: str) -> None:
                bar.update(1, label)

            result = experiments.EXPERIMENTS[name](pipe, n, tick)
        paths = save_result(out_dir, result, pipe.provenance(name))
        done[name] = result
        click.echo(f"{name}: {result.seconds:.1f} s -> {', '.join(str(p) for p in paths)}")
    return done


def _experiment_command(name: str) -> click.Command:
    @click.command(name, help=f"Run the '{name}' experiment; results into DIR.")
    @_runs_option
    @_dir_option
    @config_options
    def cmd(runs: int | None, out_dir: Path, cfg) -> None:
        _run_experiments((name,), runs, out_dir, cfg)

    return cmd


@click.group("eval")
def command() -> None:
    """Reproduce the paper's experiments (docs/CONVENTIONS.md §8)."""


for _name in NAMES:
    if _name != "partial":
        command.add_command(_experiment_command(_name))


@command.command("partial", help="Run the 'partial' experiment (Fig. 12); results into DIR.")
@_runs_option
@click.option("--views", type=click.IntRange(1, 12), default=None,
              help="Views per run at most: a run without a grasp on its first k views plans "
                   "again with view k+1 (default: eval.partial_views, 1).")
@_dir_option
@config_options
def partial_command(runs: int | None, views: int | None, out_dir: Path, cfg) -> None:
    if views is not None:
        from fgs.config import replace_section

        cfg = replace_section(cfg, "eval", partial_views=views)
    _run_experiments(("partial",), runs, out_dir, cfg)


@command.command("all")
@_runs_option
@_dir_option
@config_options
def all_command(runs: int | None, out_dir: Path, cfg) -> None:
    """Every experiment, then DIR/REPORT.md; prints the runtime."""
    from fgs.eval.store import write_report_for

    t0 = time.perf_counter()
    _run_experiments(NAMES, runs, out_dir, cfg)
    elapsed = time.perf_counter() - t0
    path = write_report_for(out_dir, runtime_s=elapsed)
    click.echo(f"report: {path}")
    click.echo(f"fgs eval all: {elapsed / 60:.1f} min")


@command.command("hold")
@click.argument("grasps", nargs=-1, type=click.Path(dir_okay=False, path_type=Path))
@_dir_option
@click.option("--sweep", is_flag=True,
              help="Also vary friction, torsional friction, finger torque, mass, the worm gear, "
                   "pre-open and squeeze, one at a time (fgs.eval.hold.SWEEP).")
@click.option("--judge", is_flag=True,
              help="Also test every realized grasp, stable or not, and report how often Q with "
                   "point contacts and with line contacts gives the hold test's verdict.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of an embedded Dask LocalCluster (default: batch.workers); "
                   "1 runs every test in this process.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run the tests on an existing Dask cluster, e.g. tcp://host:8786.")
@config_options
def hold_command(grasps: tuple[Path, ...], out_dir: Path, sweep: bool, judge: bool,
                 workers: int | None, scheduler: str | None, cfg) -> None:
    """The dynamic hold test of every stable grasp in GRASPS (default: the eval objects'
    artifacts/<object>/<size>/grasps.h5), beside the stable share, and the two controls.
    Each pass (the grasps, a control, a sweep setting) is one Dask task."""
    import contextlib

    from fgs.artifacts.core import InputRef, Provenance
    from fgs.batch.runner import open_client
    from fgs.eval.hold import default_files, hold, passes_per_file
    from fgs.eval.results import table_rows
    from fgs.eval.store import save_result

    if workers is not None and scheduler is not None:
        raise click.UsageError("give either --workers or --scheduler, not both")
    files = list(grasps) or default_files(cfg)
    for f in files:
        if not Path(f).is_file():
            raise click.BadParameter(f"{f} does not exist", param_hint="GRASPS")
    n = workers or cfg.batch.workers
    with (contextlib.nullcontext(None) if scheduler is None and n == 1
          else open_client(cfg, n, scheduler)) as client, \
            progress_bar(len(files) * passes_per_file(sweep, judge), "hold", show_pos=True,
                         item_show_func=lambda s: s) as bar:
        def tick(label: str) -> None:
            bar.update(1, label)

        result = hold(cfg, files, sweep, tick, client=client, judge=judge)
    prov = Provenance(stage="eval", config={"experiment": "hold", "hold": cfg.section("hold"),
                                            "quality": cfg.section("quality")},
                      seed=cfg.seed, inputs=tuple(InputRef.of("grasps", f) for f in files))
    paths = save_result(out_dir, result, prov)
    for r in table_rows(result.tables["hold"]):
        if judge and r["judged"]:
            click.echo(f"{r['object']} {r['size']}: judged {r['judged']:.0f} realized grasps, "
                       f"hold {r['judged_hold_pct']:.0f} %; point contacts call "
                       f"{r['point_stable_pct']:.0f} % stable, agree {r['point_agree_pct']:.0f} %;"
                       f" line contacts {r['line_stable_pct']:.0f} %, agree "
                       f"{r['line_agree_pct']:.0f} %")
        if not r["tested"]:
            click.echo(f"{r['object']} {r['size']}: stable {r['stable_pct']:.0f} % of "
                       f"{r['runs']:.0f}, no stable grasp to test")
            continue
        click.echo(f"{r['object']} {r['size']}: stable {r['stable_pct']:.0f} % of {r['runs']:.0f}, "
                   f"hold {r['hold_pct']:.0f} % of {r['tested']:.0f} stable; controls: backed off "
                   f"{r['backoff_hold_pct']:.0f} % ({r['backoff_gripping_pct']:.0f} % still gripping "
                   f"with 3 fingers; the rest hold {r['backoff_released_hold_pct']:.0f} %), open "
                   f"{r['open_hold_pct']:.0f} %")
    click.echo(f"hold: {result.seconds:.1f} s on {result.meta['workers']} worker(s) -> "
               f"{', '.join(str(p) for p in paths)}")


@command.command("report")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--runtime", "runtime_s", type=float, default=None,
              help="Wall time of the experiments, s (default: the sum of their own times).")
def report_command(out_dir: Path, runtime_s: float | None) -> None:
    """Write OUT_DIR/REPORT.md from the eval artifacts in OUT_DIR."""
    from fgs.eval.store import write_report_for

    click.echo(f"report: {write_report_for(out_dir, runtime_s=runtime_s)}")


@command.command("scan")
@click.argument("object_spec", metavar="OBJECT")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Cloud file (.npy (n,6) / .ply / .xyz with normals), scan artifact (.h5), or "
                   "depth images (.png: 16-bit mm per view, with NAME.intrinsics.json and "
                   "NAME[-i].pose.json for `fgs extract --intrinsics/--extrinsics`).")
@click.option("--partial", is_flag=True, help="One view (sensor.partial_azimuth_deg) instead of "
                                               "the full multi-view circle.")
@click.option("--seed-index", type=int, default=0, show_default=True,
              help="Index of the noise generator under the root seed.")
@config_options
def scan_command(object_spec: str, output: Path, partial: bool, seed_index: int, cfg) -> None:
    """Scan OBJECT (a catalogue name or mesh file) with the virtual depth sensor."""
    from fgs.eval.scanning import scan_object

    record, provenance = scan_object(cfg, object_spec, partial, seed_index)
    if output.suffix.lower() in (".h5", ".hdf5"):
        from fgs.artifacts import scan as artifact

        artifact.write(output, record, provenance)
    elif output.suffix.lower() == ".png":
        from fgs.sensor.depth import write_depth_images

        written = write_depth_images(output, record)
        output = ", ".join(str(p) for p in written)
    else:
        from fgs.sensor.export import write_cloud

        write_cloud(output, record.points, record.normals)
    echo_kv([
        ("object", provenance.object.get("name", object_spec)),
        ("views", record.n_views),
        ("rays", record.rays_cast),
        ("points", len(record.points)),
        ("noise", f"sigma {record.noise_sigma * 1e3:.3g} mm along the ray"),
        ("written", output),
    ])
