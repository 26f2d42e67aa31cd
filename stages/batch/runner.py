"""``fgs batch`` without the CLI: objects x sizes through extract -> hierarchy -> plan -> realize
as Dask tasks, the reach set built once, then one summary.

Layout of ``DIR``::

    DIR/hands/<hand>/reach.h5                  the shared reach set (one task, first)
    DIR/<object>/<size>/fingertips.h5          extract
    DIR/<object>/<size>/hierarchy.h5           hierarchy
    DIR/<object>/<size>/plans.h5               plan (reads the shared reach.h5)
    DIR/<object>/<size>/grasps.h5              realize
    DIR/summary.csv, DIR/summary.h5            one row per object and size (fgs.batch.summary)

Each stage of each object is one task (:func:`fgs.batch.tasks.stage_task`) depending on the one
before it; a task whose output is fresh returns at once, so a rerun does only what is missing.
Workers read and write ``DIR`` directly: with ``--scheduler`` every worker must see ``DIR`` and
the object files at the same paths (a shared file system).
"""

from __future__ import annotations

import contextlib
import logging
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from fgs.artifacts.core import InputRef, Provenance
from fgs.batch.objects import BatchObject
from fgs.batch.summary import BatchSummary, row, write_csv
from fgs.batch.tasks import one_line, stage_task
from fgs.config import PipelineConfig
from fgs.errors import InputError
from fgs.objects.catalogue import resolve_object

log = logging.getLogger(__name__)

#: progress(done, failed, total, label) after each object and size finishes
Progress = Callable[[int, int, int, str], None]
CHAIN = ("extract", "hierarchy", "plan", "realize")


@contextlib.contextmanager
def open_client(cfg: PipelineConfig, workers: int | None = None,
                scheduler: str | None = None) -> Iterator[Any]:
    """A Dask ``Client``: on ``scheduler`` (``tcp://host:8786``) if given, else on an embedded
    LocalCluster of ``workers`` processes (default ``batch.workers``), one thread each, each
    limited to ``batch.memory_limit_gb``."""
    from distributed import Client, LocalCluster

    # Dask logs its cluster's life at INFO; fgs shows it only with -vv (debug).
    quiet = logging.getLogger().getEffectiveLevel() > logging.DEBUG
    logging.getLogger("distributed").setLevel(logging.WARNING if quiet else logging.DEBUG)
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{cfg.batch.connect_timeout_s}s")
        except OSError as exc:
            raise InputError(f"no Dask scheduler at {scheduler} ({one_line(exc)}); start one with "
                             "`dask scheduler` (docs/batch.md)") from None
        with client:
            yield client
        return
    bc = cfg.batch
    # One thread per worker process: the stages vectorise with numpy, and pybullet is not
    # thread-safe; OMP_NUM_THREADS=1 keeps BLAS from oversubscribing the cores.
    with LocalCluster(n_workers=workers or bc.workers, threads_per_worker=1, processes=True,
                      memory_limit=f"{bc.memory_limit_gb}GiB", dashboard_address=None,
                      # no dashboard, and its HTTP server on a free port: never a clash on 8787
                      scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
                      silence_logs=logging.ERROR if quiet else False,
                      env={"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                           "OPENBLAS_NUM_THREADS": "1"}) as cluster, Client(cluster) as client:
        yield client


def worker_count(client: Any) -> int:
    """How many workers the Dask ``client``'s cluster has (0 for a client without one)."""
    return len(client.scheduler_info(n_workers=-1)["workers"]) if hasattr(client, "scheduler_info") else 0


def run_batch(client: Any, cfg: PipelineConfig, objects: list[BatchObject], out_dir: Path,
              sizes: tuple[str, ...] | None = None, progress: Progress | None = None) -> BatchSummary:
    """Run every object at every size on ``client``; write and return the summary.

    ``cfg.plan.runs`` is the number of runs per object and size. Sizes are checked before any
    task is sent (a bad size is a ConfigError).
    """
    from distributed import as_completed

    out_dir = Path(out_dir).resolve()
    sizes = tuple(sizes or cfg.batch.sizes)
    for s in sizes:
        cfg.fingertip_radius(s)
    start = time.perf_counter()
    token = uuid.uuid4().hex[:8]
    retries = cfg.batch.retries
    hand = Path(cfg.reach.hand).stem
    reach_path = out_dir / "hands" / hand / "reach.h5"
    from fgs.registry import resolve_hand

    _, hand_file = resolve_hand(cfg)
    reach = client.submit(stage_task, "reach", cfg, str(reach_path),
                          fresh_inputs={"hand": str(hand_file)}, key=f"reach-{token}",
                          retries=retries, pure=False, priority=10)
    rows: dict[tuple[str, str], dict] = {}
    finals = {}
    for k, obj in enumerate(objects):
        for size in sizes:
            try:
                source = resolve_object(cfg, obj.spec)
            except Exception as exc:  # noqa: BLE001 - recorded as the object's row
                rows[(obj.name, size)] = row(obj.name, size, obj.spec, [], f"extract: {one_line(exc)}")
                continue
            args, kw = _chain(client, cfg, obj, size, source.path, out_dir, reach_path, reach,
                              token, retries, -k)
            finals[client.submit(*args, **kw)] = (obj.name, size, obj.spec)
    total = len(rows) + len(finals)
    done = failed = len(rows)
    if progress is not None and rows:
        progress(done, failed, total, "")
    for fut in as_completed(list(finals)):
        name, size, spec = finals[fut]
        if fut.status == "finished":
            r = row(name, size, spec, fut.result())
        else:  # a worker died on every retry (KilledWorker) or the cluster went away
            r = row(name, size, spec, [], f"worker: {one_line(fut.exception())}")
        rows[(name, size)] = r
        done += 1
        failed += r["status"] != "ok"
        if progress is not None:
            progress(done, failed, total, f"{name} {size}")
    reach_rec = _reach_record(reach)
    ordered = tuple(rows[(o.name, s)] for o in objects for s in sizes if (o.name, s) in rows)
    meta = {"workers": worker_count(client),
            "scheduler": str(getattr(getattr(client, "scheduler", None), "address", "")),
            "wall_s": time.perf_counter() - start, "sizes": list(sizes), "runs": cfg.plan.runs,
            "reach_path": str(reach_path), "reach_ran": bool(reach_rec.get("ran")),
            "reach_time_s": reach_rec.get("time_s", 0.0), "reach_error": reach_rec.get("error", ""),
            "reach_peak_rss_mb": reach_rec.get("peak_rss", 0) / 2**20}
    summary = BatchSummary(ordered, meta)
    _write(cfg, summary, out_dir, objects)
    return summary


def _chain(client, cfg, obj, size, object_path, out_dir, reach_path, reach, token, retries,
           priority):
    """Submit extract, hierarchy and plan; return the arguments of the final realize submit."""
    d = out_dir / obj.name / size
    paths = {s: d / _filename(s) for s in CHAIN}
    steps = {
        "extract": ((obj.spec,), {"fingertip": size}, {"object": str(object_path)}),
        "hierarchy": ((str(paths["extract"]),), {}, {"fingertips": str(paths["extract"])}),
        "plan": ((str(paths["hierarchy"]), str(reach_path)), {},
                 {"hierarchy": str(paths["hierarchy"]), "reach": str(reach_path)}),
        "realize": ((str(paths["plan"]),), {}, {"plans": str(paths["plan"])}),
    }
    chain = None
    for stage in CHAIN[:-1]:
        args, kwargs, fresh = steps[stage]
        chain = client.submit(stage_task, stage, cfg, str(paths[stage]), args, kwargs, fresh,
                              chain, reach if stage == "plan" else None,
                              key=f"{stage}-{obj.name}-{size}-{token}", retries=retries,
                              pure=False, priority=priority)
    args, kwargs, fresh = steps["realize"]
    return (stage_task, "realize", cfg, str(paths["realize"]), args, kwargs, fresh, chain, None), \
        {"key": f"realize-{obj.name}-{size}-{token}", "retries": retries, "pure": False,
         "priority": priority}


def _filename(stage: str) -> str:
    from fgs.registry import get

    return get(stage).filename


def _reach_record(reach) -> dict:
    if reach.status == "finished":
        return reach.result()[-1]
    return {"ran": False, "error": f"reach: worker: {one_line(reach.exception())}"}


def _write(cfg: PipelineConfig, summary: BatchSummary, out_dir: Path,
           objects: list[BatchObject]) -> None:
    from fgs.artifacts import batch as artifact

    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(out_dir / "summary.csv", summary)
    inputs = []
    for r in summary.rows:
        p = out_dir / r["object"] / r["size"] / _filename("realize")
        if r["status"] == "ok" and p.is_file():
            inputs.append(InputRef.of(f"grasps:{r['object']}/{r['size']}", p))
    prov = Provenance(stage="batch", config={s: cfg.section(s) for s in
                                             ("batch", "extract", "hierarchy", "reach", "quality",
                                              "plan", "realize")},
                      seed=cfg.seed, inputs=tuple(inputs))
    artifact.write(out_dir / "summary.h5", summary, prov)
