"""Benchmarks of ``fgs extract``: the criteria on a 10⁵-point bunny, and every demo object.

Timings are the best of a few repeats (the machine is shared); peak memory is the largest
traced allocation (``tracemalloc``, numpy included) of one extra, untimed run.
"""

from __future__ import annotations

import tracemalloc

import numpy as np

from fgs.bench import best_of
from fgs.config import load_config
from fgs.errors import FgsError
from fgs.extract.core import extract_units
from fgs.geometry.sampling import sample_surface_count
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.rng import run_rng

TARGET_S = 1.5
DEMO_OBJECTS = ("bunny", "plane", "waschmittel", "cup", "spoon", "milk_box")




def _peak_mib(fn) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def run(quick: bool = False) -> list[dict]:
    cfg = load_config()
    rows: list[dict] = []
    r1 = cfg.fingertips["r1"]
    try:
        bunny = load_object(resolve_object(cfg, "bunny").path)
    except FgsError as exc:
        return [{"name": "extract benchmarks skipped", "value": 0, "unit": "", "note": str(exc)}]
    n = 20_000 if quick else 100_000
    t_sample, (pts, nrm) = best_of(
        lambda: sample_surface_count(bunny.vertices, bunny.faces, n, np.random.default_rng(0)), 1)
    rows.append({"name": f"bunny Poisson-disk sampling to {len(pts)} points",
                 "value": round(t_sample, 3),
                 "unit": "s"})
    from fgs.extract.pipeline import closure_test

    closure = closure_test(cfg)
    call = lambda: extract_units(pts, nrm, r1, cfg.extract, rng=run_rng(0, "bench"),  # noqa: E731
                                 closure=closure)
    t, space = best_of(call, 2 if quick else 3)
    rows.append({"name": f"extract r1 on bunny, {len(pts)} points", "value": round(t, 3),
                 "unit": "s", "target": f"<= {TARGET_S}", "ok": t <= TARGET_S,
                 "n_units": space.n_units, "n_candidates": len(space.candidates)})
    rows.append({"name": f"extract r1 on bunny, {len(pts)} points: peak traced memory",
                 "value": round(_peak_mib(call), 1), "unit": "MiB", "target": "<= 1536"})
    from fgs.extract.pipeline import run_extract

    for name in DEMO_OBJECTS[:2] if quick else DEMO_OBJECTS:
        for size in ("r1",) if quick else ("r1", "r2"):
            radius = cfg.fingertips[size]
            try:
                t, (space, _) = best_of(lambda: run_extract(cfg, name, radius, size), 1)  # noqa: B023
            except FgsError as exc:
                rows.append({"name": f"extract {name} {size} (sample + normals + units)",
                             "value": float("nan"), "unit": "s", "note": str(exc)})
                continue
            rows.append({"name": f"extract {name} {size} (sample + normals + units)",
                         "value": round(t, 3), "unit": "s", "n_points": len(space.points),
                         "n_units": space.n_units})
    return rows


if __name__ == "__main__":
    for row in run(quick=True):
        print(row)
