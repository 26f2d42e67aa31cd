"""``python -m fgs.bench`` (``make bench``): every stage's benchmarks, one JSON, one table.

Each area may define ``fgs.<area>.bench.run(quick: bool) -> list[dict]``; a row is
``{"name", "value", "unit", "target" (optional, str), "ok" (optional, bool), ...}``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import resource
import sys
import time
from pathlib import Path


def best_of(fn, repeats: int = 1) -> tuple[float, object]:
    """``(best wall time s, last result)`` of calling ``fn()`` ``repeats`` times."""
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


AREAS = ("extract", "hierarchy", "reach", "quality", "plan", "realize", "sensor", "batch")


def machine() -> dict:
    import os

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="fgs.bench")
    ap.add_argument("--out", default="artifacts/bench/bench.json")
    ap.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    ap.add_argument("--only", nargs="*", default=None, help="areas to run")
    args = ap.parse_args(argv)
    rows: list[dict] = []
    t0 = time.perf_counter()
    for area in args.only or AREAS:
        try:
            mod = importlib.import_module(f"fgs.{area}.bench")
        except ModuleNotFoundError:
            continue
        print(f"[bench] {area} ...", file=sys.stderr, flush=True)
        for row in mod.run(quick=args.quick):
            row.setdefault("area", area)
            rows.append(row)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB -> MiB on Linux
    rows.append({"area": "all", "name": "peak RSS of the bench process", "value": round(peak, 1),
                 "unit": "MiB", "target": "<= 1536"})
    out = {"machine": machine(), "seconds": round(time.perf_counter() - t0, 1), "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    w = max(len(r["name"]) for r in rows)
    print(f"{'area':<10} {'benchmark':<{w}} {'value':>12} {'unit':<12} target")
    for r in rows:
        v = r["value"]
        vs = f"{v:.4g}" if isinstance(v, float) else str(v)
        flag = "" if "ok" not in r else ("  ok" if r["ok"] else "  MISSED")
        print(f"{r['area']:<10} {r['name']:<{w}} {vs:>12} {r.get('unit', ''):<12} "
              f"{r.get('target', '')}{flag}")
    print(f"machine: {out['machine']['cpu']}, {out['machine']['cores']} cores; "
          f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
