"""``fgs eval hold``: the dynamic hold test over realized grasps, beside their stable share.

For every ``grasps.h5`` given (default: ``artifacts/<object>/<size>/grasps.h5`` of the eval
objects and sizes that exist) the chosen grasp of every stable run is tested as realized and
as the two controls (palm backed off along its approach; fingers open), with the ``hold``
section's settings (:mod:`fgs.realize.hold`). A backed-off hand whose three fingers still touch
the object after the squeeze grips it elsewhere on the same faces (pads along a box side or a
mug's body): the row gives that share and, as the control proper, the hold share of the
backed-off tests where fewer than three fingers touch. With ``sweep``, the hold share is measured again
with one setting of :data:`SWEEP` changed at a time (friction, torsional friction, finger torque,
object mass, drive, pre-open, squeeze).

Every pass (one file under one setting or control) is an independent job
(:func:`hold_job`): in this process, or as Dask tasks on a LocalCluster or a scheduler
(``fgs eval hold --workers N | --scheduler ADDRESS``). Each grasp is tested in a world of its
own, so where a pass runs does not change its result.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fgs.config import PipelineConfig
from fgs.errors import InputError
from fgs.eval.results import EvalResult, make_table
from fgs.realize.hold import DIRECTIONS, hold_rates

log = logging.getLogger(__name__)

#: the sensitivity sweep: (hold config key, values); each varied alone around the defaults
SWEEP = (("friction", (0.3, 0.5, 0.8)), ("spinning", (0.0, 0.001, 0.002, 0.004)),
         ("torque", (0.5, 1.0, 2.0)), ("mass", (0.1, 0.2, 0.5)),
         ("worm", (False, True)), ("preopen_deg", (2.0, 5.0, 10.0)),
         ("squeeze_deg", (5.0, 10.0, 20.0)))


def default_files(cfg: PipelineConfig) -> list[Path]:
    """The eval objects' and sizes' ``grasps.h5`` under the artifacts directory that exist."""
    root = cfg.resolve("artifacts")
    files = [root / o / s / "grasps.h5" for o in cfg.eval.objects for s in cfg.eval.sizes]
    return [f for f in files if f.is_file()]


def _pct(v: float) -> float:
    return 100.0 * v


def _load(path: Path):
    from fgs.artifacts import grasps as artifact
    from fgs.hand import load_hand
    from fgs.objects.load import load_object

    grasps, prov = artifact.read(path, check_fresh=False)
    obj = dict(prov.object)
    mesh = Path(str(obj.get("path", "")))
    if not mesh.is_file():
        raise InputError(f"{path}: its object mesh {mesh} is missing")
    return grasps, load_hand(grasps.hand), load_object(mesh, float(obj.get("scale", 1.0))), obj


def hold_job(cfg: PipelineConfig, path: str, control: str = "grasp", *_after: Any,
             which: str = "stable") -> list:
    """One pass of the hold test: every stable grasp of ``path`` (grasps.h5) under ``cfg``, as
    realized or as a control (``which="realized"``: every grasp realized with only the pads
    touching, stable or not). A plain function of picklable arguments, so a Dask worker can run
    it (``_after``: futures it waits for, the mesh's decomposition)."""
    from fgs.realize.pipeline import run_holds

    grasps, hand, geom, _ = _load(Path(path))
    return run_holds(cfg, hand, geom, grasps, control, which)


def _decompose(cfg: PipelineConfig, path: str) -> str:
    """The convex decomposition of ``path``'s mesh, made (or found) once before its passes."""
    from fgs.realize.holdsim import convex_parts
    from fgs.realize.pipeline import convex_cache

    _, _, geom, _ = _load(Path(path))
    return str(convex_parts(geom.vertices, geom.faces, convex_cache(cfg), cfg.hold.vhacd_resolution))


def _passes(cfg: PipelineConfig, sweep: bool, judge: bool = False
            ) -> list[tuple[tuple, PipelineConfig, str]]:
    """The passes per file: ``(tag, config, control)``, tag ``(control,)``, ``("judge",)`` (every
    realized grasp, stable or not, as realized) or ``(key, value)``."""
    out = [((c,), cfg, c) for c in ("grasp", "backoff", "open")]
    if judge:
        out.append((("judge",), cfg, "grasp"))
    if sweep:
        for key, values in SWEEP:
            for v in values:
                c = dataclasses.replace(cfg, hold=dataclasses.replace(cfg.hold, **{key: v}))
                out.append(((key, v), c, "grasp"))
    return out


def passes_per_file(sweep: bool, judge: bool = False) -> int:
    """How many passes :func:`hold` makes per file (the grasps, two controls, the judge pass,
    the sweep)."""
    return 3 + int(judge) + (sum(len(v) for _, v in SWEEP) if sweep else 0)


def _run_passes(cfg: PipelineConfig, files: Sequence[Path], loaded: Sequence[tuple],
                sweep: bool, client: Any, tick: Callable[[str], None],
                judge: bool = False) -> dict[tuple, list]:
    """Every pass of every file: ``{(file index, *tag): [HoldResult]}``. In this process when
    ``client`` is None, on the files as ``loaded`` (:func:`_load`), else as Dask tasks that
    load them (the decomposition of each mesh first, one task)."""
    from fgs.realize.pipeline import run_holds

    jobs = [(i, tag, c, control) for i, f in enumerate(files)
            for tag, c, control in _passes(cfg, sweep, judge)]

    def which(tag: tuple) -> str:
        return "realized" if tag == ("judge",) else "stable"

    label = {i: Path(f).parent.parent.name for i, f in enumerate(files)}
    out: dict[tuple, list] = {}
    if client is None:
        for i, tag, c, control in jobs:
            grasps, hand, geom, _ = loaded[i]
            out[(i, *tag)] = run_holds(c, hand, geom, grasps, control, which(tag))
            tick(f"{label[i]} {'='.join(map(str, tag))}")
        return out
    from distributed import as_completed

    warm = {i: client.submit(_decompose, cfg, str(f), pure=False) for i, f in enumerate(files)}
    futures = {client.submit(hold_job, c, str(files[i]), control, warm[i], which=which(tag),
                             pure=False): (i, *tag)
               for i, tag, c, control in jobs}
    for fut in as_completed(list(futures)):
        key = futures[fut]
        out[key] = fut.result()
        tick(f"{label[key[0]]} {'='.join(map(str, key[1:]))}")
    return out


def hold(cfg: PipelineConfig, files: Sequence[Path], sweep: bool = False,
         tick: Callable[[str], None] = lambda _: None, client: Any = None,
         judge: bool = False) -> EvalResult:
    """The hold experiment over ``files`` (grasps.h5); one row per file. Each pass (the grasps,
    each control, each sweep setting) is an independent job: run in this process, or on the
    Dask ``client`` given (:func:`fgs.batch.runner.open_client`), with the same results.

    ``judge``: also every realized grasp with only the pads touching, stable or not, and how
    often each model of Q (one point per pad, the pads' contact segments: docs/realize.md,
    "Line contacts") gives the hold test's verdict (:func:`judge_row`)."""
    from fgs.batch.runner import worker_count
    from fgs.realize.distinct import count_distinct
    from fgs.realize.pipeline import hold_friction

    if not files:
        raise InputError("no grasps.h5 to test (give files, or build artifacts/<object>/<size>/"
                         "grasps.h5 first, e.g. `make artifacts/bunny/r1/grasps.h5`)")
    t0 = time.perf_counter()
    mu = hold_friction(cfg)
    loaded = [_load(Path(p)) for p in files]  # every file's inputs are checked before any test
    done = _run_passes(cfg, files, loaded, sweep, client, tick, judge)
    rows, sens = [], []
    for i, (path, (grasps, _, _, obj)) in enumerate(zip(files, loaded, strict=True)):
        label = f"{obj.get('name', Path(path).parent.parent.name)}"
        size = Path(path).parent.name
        stable = [r for r in grasps.runs if r.stable]
        row: dict[str, Any] = {
            "object": label, "size": size, "runs": len(grasps.runs),
            "stable_pct": _pct(len(stable) / max(len(grasps.runs), 1)),
            "distinct_stable": count_distinct(*_finals(stable)) if stable else 0,
            "tested": len(stable)}
        res = done[(i, "grasp")]
        rates = hold_rates(res)
        row["hold_pct"] = _pct(rates["hold"])
        for d in DIRECTIONS:
            row[f"hold_{d}_pct"] = _pct(rates[d])
        row["gripping_pct"] = _pct(_gripping(res))
        for control in ("backoff", "open"):
            ctl = done[(i, control)]
            row[f"{control}_hold_pct"] = _pct(hold_rates(ctl)["hold"])
            if control == "backoff":
                # where the backed-off hand still grips with all three fingers it is another
                # grasp of the same faces, not a control: the control is the rest
                row["backoff_gripping_pct"] = _pct(_gripping(ctl))
                row["backoff_released_hold_pct"] = _pct(hold_rates(
                    [r for r in ctl if 0 <= r.fingers < 3])["hold"])
        if judge:
            row.update(judge_row(grasps, done[(i, "judge")]))
        rows.append(row)
        if sweep and stable:
            for tag, c, _ in _passes(cfg, True):
                if len(tag) != 2:  # the grasps and the controls, above
                    continue
                key, v = tag
                r = hold_rates(done[(i, *tag)])
                sens.append({"object": label, "size": size, "parameter": key, "value": v,
                             "friction": hold_friction(c), "torque": c.hold.torque,
                             "mass": c.hold.mass, "tested": len(stable),
                             "hold_pct": _pct(r["hold"])})
    cols = (["object", "size", "runs", "stable_pct", "distinct_stable", "tested", "hold_pct"]
            + [f"hold_{d}_pct" for d in DIRECTIONS]
            + ["gripping_pct", "backoff_hold_pct", "backoff_gripping_pct",
               "backoff_released_hold_pct", "open_hold_pct"]
            + (list(JUDGE_COLUMNS) if judge else []))
    tables = {"hold": make_table(rows, cols)}
    if sens:
        tables["sensitivity"] = make_table(sens, ["object", "size", "parameter", "value",
                                                  "friction", "torque", "mass", "tested",
                                                  "hold_pct"])
    runs = sorted({int(r["runs"]) for r in rows})
    workers = 1 if client is None else worker_count(client)
    return EvalResult("hold", tables, {}, {"files": [str(f) for f in files], "friction": mu,
                                           "hold": cfg.section("hold"), "workers": workers,
                                           "runs": runs[0] if len(runs) == 1 else "varies"},
                      time.perf_counter() - t0)


#: the judge pass's columns (:func:`judge_row`)
JUDGE_COLUMNS = ("judged", "judged_hold_pct", "point_stable_pct", "point_agree_pct",
                 "line_stable_pct", "line_agree_pct")


def judge_row(grasps, results) -> dict[str, float]:
    """How the two models of Q judge the grasps the hold test tried (``results``, one
    :class:`fgs.realize.hold.HoldResult` per realized run of ``grasps``): ``judged`` grasps,
    the share held, and per model (``point``: ``q_point``; ``line``: ``q_line``) the share it
    calls stable and the share where that verdict is the hold test's (NaN: not recorded)."""
    import numpy as np

    held = np.array([r.holds for r in results], bool)
    finals = [grasps.runs[r.run].final for r in results]
    out: dict[str, float] = {"judged": len(results), "judged_hold_pct": _pct(
        float(held.mean())) if len(held) else float("nan")}
    for model in ("point", "line"):
        verdicts = [f.stable_with(model) for f in finals]
        if not verdicts or None in verdicts:
            out[f"{model}_stable_pct"] = out[f"{model}_agree_pct"] = float("nan")
            continue
        says = np.array(verdicts, bool)
        out[f"{model}_stable_pct"] = _pct(float(says.mean()))
        out[f"{model}_agree_pct"] = _pct(float((says == held).mean()))
    return out


def _gripping(results) -> float:
    """Share of ``results`` whose hand touched the object with all three fingers after the
    squeeze (NaN when empty)."""
    import numpy as np

    return float(np.mean([r.fingers == 3 for r in results])) if results else float("nan")


def _finals(runs):
    import numpy as np

    return (np.array([r.final.palm2obj for r in runs]), np.array([r.final.joints for r in runs]))
