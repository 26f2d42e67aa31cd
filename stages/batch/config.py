"""Configuration of ``fgs batch`` (the ``batch`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class BatchConfig:
    """The whole pipeline over many objects as Dask tasks (docs/batch.md)."""

    sizes: tuple[str, ...] = param(("r1",), "fingertip sizes every object runs with (keys of `fingertips`); --sizes overrides")
    workers: int = param(2, "worker processes of the embedded LocalCluster (one thread each); --workers overrides", ge=1, le=512)
    memory_limit_gb: float = param(2.0, "memory limit per worker, GiB: Dask pauses a worker at 80 % and restarts it at 95 % (the task is retried)", gt=0.1, le=1024)
    retries: int = param(2, "times Dask reruns a task whose worker died (killed, or over its memory limit)", ge=0, le=10)
    connect_timeout_s: float = param(10.0, "how long --scheduler waits for the scheduler to answer, s", gt=0, le=600)
    rss_interval_s: float = param(0.05, "sampling interval of the per-task peak resident memory, s", gt=0.001, le=10)
