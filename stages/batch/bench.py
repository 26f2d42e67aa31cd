"""Scaling of ``fgs batch`` from 1 to 2 workers, measured side by side in one process.

The same objects (pybullet_data's ``random_urdfs`` at their URDF scale) run twice into fresh
directories, first on a LocalCluster of 1 worker, then of 2; each run builds its own reach set,
so both do identical work. Besides the wall times, each row gives the CPU seconds the worker
processes got per wall second (``cores obtained``, from ``RUSAGE_CHILDREN`` once the cluster has
shut down) and the load average, since on a shared machine the ratio is bounded by the cores the
other processes leave. ``python -m fgs.bench --only batch`` (``--quick``: 4 objects, 2 runs;
else 12 objects, 5 runs, at the r1 size).
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from pathlib import Path


def objects(n: int) -> list[str]:
    import pybullet_data

    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    return [str(root / f"{i:03d}" / f"{i:03d}.urdf") for i in range(n)]


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def timed_batch(specs: list[str], workers: int, runs: int,
                out: Path) -> tuple[float, float, object]:
    """``(wall s, worker CPU s, summary)`` of one batch on a fresh LocalCluster."""
    from fgs.batch.objects import expand_objects
    from fgs.batch.runner import open_client, run_batch
    from fgs.config import load_config, replace_section

    cfg = replace_section(load_config(), "plan", runs=runs)
    items = expand_objects(cfg, specs)
    cpu0, t0 = _children_cpu(), time.perf_counter()
    with open_client(cfg, workers=workers) as client:
        summary = run_batch(client, cfg, items, out, ("r1",))
    return time.perf_counter() - t0, _children_cpu() - cpu0, summary


def run(quick: bool) -> list[dict]:
    n, runs = (4, 2) if quick else (12, 5)
    specs = objects(n)
    rows: list[dict] = []
    walls = {}
    with tempfile.TemporaryDirectory(prefix="fgs-batch-bench-") as tmp:
        for workers in (1, 2):
            load = os.getloadavg()[0]
            wall, cpu, summary = timed_batch(specs, workers, runs, Path(tmp) / f"w{workers}")
            walls[workers] = wall
            rows.append({"name": f"batch of {n} random_urdfs x {runs} runs, {workers} worker(s)",
                         "value": round(wall, 1), "unit": "s",
                         "failed": len(summary.failed), "stages_run": summary.stages_run})
            rows.append({"name": f"cores obtained, {workers} worker(s) (load avg {load:.1f} before)",
                         "value": round(cpu / wall, 2), "unit": "CPU s / s"})
            peak = max(r["peak_rss_mb"] for r in summary.rows)
            rows.append({"name": f"peak task RSS, {workers} worker(s)", "value": round(peak, 1),
                         "unit": "MiB", "target": "<= 2048 (batch.memory_limit_gb)",
                         "ok": peak <= 2048})
    ratio = walls[1] / walls[2]
    # No target: on a shared machine the ratio is set by the cores the others leave (see above).
    rows.append({"name": "batch speed-up, 2 workers vs 1", "value": round(ratio, 2), "unit": "x"})
    return rows
