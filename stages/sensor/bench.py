"""Sensor benchmark: scan rate of a full multi-view scan of the bunny (``python -m fgs.bench``)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from fgs.config import load_config
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.sensor.core import full_scan

TARGET_POINTS_PER_S = 100_000


def run(quick: bool = False) -> list[dict]:
    cfg = load_config()
    src = resolve_object(cfg, "bunny")
    geom = load_object(src.path, src.scale)
    sensor = cfg.sensor if not quick else dataclasses.replace(cfg.sensor, views=2)
    full_scan(geom.vertices, geom.faces, sensor, np.random.default_rng(0))  # warm-up (open3d init)
    reps = 1 if quick else 3
    t0 = time.perf_counter()
    for i in range(reps):
        s = full_scan(geom.vertices, geom.faces, sensor, np.random.default_rng(i))
    dt = (time.perf_counter() - t0) / reps
    rate = len(s.points) / dt
    return [
        {"name": f"full scan of the bunny ({sensor.views} views, {sensor.width}x{sensor.height})",
         "value": round(dt, 3), "unit": "s", "target": "<= 2", "ok": dt <= 2.0},
        {"name": "scan rate (points with normals)", "value": round(rate), "unit": "points/s",
         "target": f">= {TARGET_POINTS_PER_S}", "ok": rate >= TARGET_POINTS_PER_S,
         "points": len(s.points), "rays": s.rays_cast},
    ]
