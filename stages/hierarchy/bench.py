"""Benchmark of ``fgs hierarchy``: 5 000 units (target ≤ 1 s) and peak traced memory."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from fgs.hierarchy.config import HierarchyConfig
from fgs.hierarchy.core import build_hierarchy

TARGET_S = 1.0


def _units(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Units on an ellipsoid (0.1 × 0.06 × 0.2 m), outward normals."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    axes = np.array([0.05, 0.03, 0.1])
    p = d * axes
    nrm = p / axes**2
    return p, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def run(quick: bool = False) -> list[dict]:
    cfg = HierarchyConfig()
    rows = []
    for n in (1000,) if quick else (1000, 5000):
        p, nrm = _units(n)
        c = p.mean(0)
        L = float(np.linalg.norm(p - c, axis=1).max())
        best = float("inf")
        for _ in range(2 if quick else 3):
            t0 = time.perf_counter()
            h = build_hierarchy(p, nrm, c, L, cfg)
            best = min(best, time.perf_counter() - t0)
        row = {"name": f"hierarchy over {n} units", "value": round(best, 3), "unit": "s",
               "level_sizes": list(h.level_sizes)}
        if n == 5000:
            row.update(target=f"<= {TARGET_S}", ok=best <= TARGET_S)
        rows.append(row)
        tracemalloc.start()
        build_hierarchy(p, nrm, c, L, cfg)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        rows.append({"name": f"hierarchy over {n} units: peak traced memory",
                     "value": round(peak, 1), "unit": "MiB", "target": "<= 1536"})
    return rows


if __name__ == "__main__":
    for row in run(quick=True):
        print(row)
