"""``fgs.realize`` benchmarks (collected by ``python -m fgs.bench``).

Realization time per round on every demo object: crude hypotheses
(:func:`fgs.realize.synthetic.random_hypotheses`: random coupled postures aligned onto the mesh)
are realized one by one in a single simulator, as ``fgs realize`` does. Rows: the median and
90th percentile time per attempt (target: median <= 0.2 s), the median over the attempts that
get to the descent (step 4, the expensive ones), and the share of attempts that realize.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from fgs.config import load_config
from fgs.errors import FgsError
from fgs.objects.catalogue import resolve_object
from fgs.objects.load import load_object
from fgs.rng import run_rng

TARGET_S = 0.2


def _object_rows(cfg, name: str, hand, spec, urdf: Path, n: int) -> list[dict]:
    from fgs.realize.core import realize_hypothesis
    from fgs.realize.sim import Simulator
    from fgs.realize.surface import SurfaceNormals, mass_properties, quality_function
    from fgs.realize.synthetic import random_hypotheses

    src = resolve_object(cfg, name)
    geom = load_object(src.path, src.scale)
    hyps = random_hypotheses(hand, geom.vertices, geom.faces, n, run_rng(cfg.seed, "realize.bench"))
    c, lam = mass_properties(geom.vertices, geom.faces)
    quality = quality_function(c, lam, cfg.quality.friction, cfg.quality.cone_edges)
    normals = SurfaceNormals(geom.vertices, geom.faces)
    times, deep, ok = [], [], []
    t_load = time.perf_counter()
    with Simulator(urdf, hand.joint_names, geom.vertices, geom.faces) as sim:
        t_load = time.perf_counter() - t_load
        for h in hyps:
            t0 = time.perf_counter()
            res = realize_hypothesis(sim, spec, h, cfg.realize, quality, normals)
            dt = time.perf_counter() - t0
            times.append(dt)
            if len(res.error_trace):
                deep.append(dt)
            ok.append(res.ok)
    med = float(np.median(times))
    return [
        {"name": f"realize.time_per_round.{name}", "value": med, "unit": "s",
         "target": f"median <= {TARGET_S}", "ok": med <= TARGET_S,
         "p90": float(np.percentile(times, 90)), "attempts": n, "faces": len(geom.faces)},
        {"name": f"realize.time_per_descent_round.{name}",
         "value": float(np.median(deep)) if deep else float("nan"), "unit": "s",
         "attempts": len(deep)},
        {"name": f"realize.realized_share.{name}", "value": float(np.mean(ok)), "unit": "",
         "note": "crude random hypotheses, not planned ones"},
        {"name": f"realize.load_mesh.{name}", "value": t_load, "unit": "s"},
    ]


def run(quick: bool) -> list[dict]:
    from fgs.hand import load_hand
    from fgs.hand.urdf import write_urdf
    from fgs.realize.handspec import from_hand_model

    cfg = load_config()
    hand = load_hand(cfg.reach.hand)
    spec = from_hand_model(hand)
    names = ["bunny"] if quick else list(cfg.objects)
    n = 10 if quick else 40
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="fgs-realize-bench-") as tmp:
        urdf = write_urdf(hand, Path(tmp) / "hand.urdf")
        for name in names:
            try:
                rows.extend(_object_rows(cfg, name, hand, spec, urdf, n))
            except FgsError as exc:
                rows.append({"name": f"realize.time_per_round.{name}", "value": float("nan"),
                             "unit": "s", "target": f"median <= {TARGET_S}", "ok": False,
                             "note": str(exc)})
    return rows


if __name__ == "__main__":
    for row in run(quick=False):
        print(row)
