"""Benchmark of the grasp quality: ε evaluations per second on 3 contacts × 8 cone edges, one core."""

from __future__ import annotations

import time

import numpy as np

from fgs.quality.core import cone_wrenches, epsilon, epsilon_reference


def _grasps(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    nin = -p + 0.3 * rng.normal(size=p.shape)
    nin /= np.linalg.norm(nin, axis=-1, keepdims=True)
    return np.array([cone_wrenches(a, b, np.zeros(3), 1.0, 0.5, 8) for a, b in zip(p, nin, strict=True)])


def _rate(fn, n: int) -> float:
    t0 = time.perf_counter()
    fn()
    return n / (time.perf_counter() - t0)


def run(quick: bool = False) -> list[dict]:
    n = 1024 if quick else 8192
    w = _grasps(n)
    epsilon(w[:64])  # warm-up
    batch = max(_rate(lambda: epsilon(w), n) for _ in range(2 if quick else 3))
    m = 64 if quick else 256
    ref = _rate(lambda: [epsilon_reference(g) for g in w[:m]], m)
    single = _rate(lambda: [epsilon(w[i:i + 1]) for i in range(m)], m)
    return [
        {"name": "epsilon batch (3x8 wrenches)", "value": round(batch), "unit": "evals/s",
         "target": ">= 2000", "ok": batch >= 2000},
        {"name": "epsilon one grasp per call", "value": round(single), "unit": "evals/s"},
        {"name": "epsilon qhull reference", "value": round(ref), "unit": "evals/s"},
    ]


if __name__ == "__main__":
    for row in run(quick=True):
        print(row)
