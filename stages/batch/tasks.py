"""What a Dask worker runs for ``fgs batch``: one stage of one object, as a plain function.

:func:`stage_task` runs registry stage ``name`` (``fgs.registry``) unless its output is fresh
(:func:`fgs.registry.is_fresh`), and returns a small picklable record (a dict, see
:func:`_record`) instead of raising: an object whose input is bad ends with its one-line error
and the tasks after it pass that error on without running. Only a dying worker (killed, out of
memory) surfaces as a Dask error; Dask reruns the task on another worker (``batch.retries``),
and the stage's atomic write means a killed task leaves no artifact behind.

The peak resident memory of the worker process while the task ran is sampled every
``batch.rss_interval_s`` by a thread (psutil, which Dask itself depends on).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

from fgs.config import PipelineConfig
from fgs.errors import FgsError

log = logging.getLogger(__name__)


class PeakRss:
    """Context manager: ``peak`` = the highest RSS (bytes) of this process seen while inside."""

    def __init__(self, interval_s: float) -> None:
        import psutil

        self._proc = psutil.Process()
        self._interval = interval_s
        self._stop = threading.Event()
        self.peak = 0

    def _sample(self) -> None:
        self.peak = max(self.peak, self._proc.memory_info().rss)

    def _loop(self) -> None:
        while not self._stop.wait(self._interval):
            self._sample()

    def __enter__(self) -> PeakRss:
        self._sample()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()


def one_line(exc: BaseException) -> str:
    """An exception as one line: an FgsError's message, else ``Type: message``."""
    text = " ".join(str(exc).split())
    return text if isinstance(exc, FgsError) else f"{type(exc).__name__}: {text}".rstrip(": ")


def _record(name: str, output: Path, ran: bool = False, error: str = "", time_s: float = 0.0,
            peak_rss: int = 0, stats: dict | None = None) -> dict:
    return {"stage": name, "output": str(output), "ran": ran, "error": error,
            "time_s": time_s, "peak_rss": peak_rss, "stats": stats or {}}


def _stats(name: str, output: Path) -> dict:
    """The figures the batch summary takes from a finished artifact."""
    if name == "extract":
        from fgs.artifacts import fingertips

        return {"units": fingertips.summary(output)["n_units"]}
    if name == "realize":
        from fgs.artifacts import grasps

        s = grasps.summary(output)
        return {"runs": s["runs"], "stable_rate": s["stable_rate"], "rounds_mean": s["rounds_mean"]}
    return {}


def stage_task(name: str, cfg: PipelineConfig, output: str, args: tuple = (),
               kwargs: dict | None = None, fresh_inputs: dict | None = None,
               chain: list[dict] | None = None, needs: list[dict] | None = None) -> list[dict]:
    """Run stage ``name`` writing ``output``; return ``chain`` + this stage's record.

    args, kwargs : passed to the stage's run function after ``cfg`` (``output`` by keyword);
    fresh_inputs : role -> path, and kwargs, decide whether ``output`` is fresh (then skipped);
    chain : the records of this object's earlier stages; needs : the records of a shared
    stage (the reach set) this one reads. Any error upstream is passed on without running.
    """
    from fgs.registry import get, is_fresh

    chain = list(chain or [])
    kwargs = dict(kwargs or {})
    out = Path(output)
    upstream = [r for r in [*chain, *(needs or [])] if r["error"]]
    if upstream:
        return [*chain, _record(name, out, error=upstream[0]["error"])]
    ran, error = False, ""
    start = time.perf_counter()
    with PeakRss(cfg.batch.rss_interval_s) as rss:
        try:
            if not is_fresh(name, cfg, out, fresh_inputs or {}, **kwargs):
                get(name).run(cfg, *args, output=out, **kwargs)
                ran = True
            stats = _stats(name, out)
        except Exception as exc:  # noqa: BLE001 - one object's failure is a row of the summary
            error, stats = f"{name}: {one_line(exc)}", {}
            log.info("%s failed: %s", out, error)
    return [*chain, _record(name, out, ran, error, time.perf_counter() - start, rss.peak, stats)]
