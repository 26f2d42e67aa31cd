"""Rerun logging of ``fgs plan --record``: per run, the contacts moving through the levels and
the Θ / Q / R curves over the iterations (paper Fig. 13 left). Object frame.

Entities: ``plan/cloud`` (static), ``plan/run_<i>/contacts`` (the current grasp's three
contacts, coloured by finger) and ``plan/run_<i>/final`` (each round's level-0 hypothesis, with
its outcome), ``curves/run_<i>/{theta,q,r,level}`` scalars on the ``iteration`` timeline.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fgs.plan.core import PlanResult

FINGER_COLOURS = np.array([(230, 80, 60), (60, 160, 230), (90, 200, 90)], dtype=np.uint8)
#: Runs logged in full (the recording stays small for 100 runs).
MAX_RUNS = 10
#: Cloud points logged.
MAX_POINTS = 30_000


def log_plan(rec: Any, result: PlanResult, cloud: np.ndarray, max_runs: int = MAX_RUNS) -> None:
    """Log the first ``max_runs`` runs of ``result`` over the object's ``cloud (n, 3)``."""
    import rerun as rr

    rec.log("plan", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    stride = max(1, len(cloud) // MAX_POINTS)
    rec.log("plan/cloud", rr.Points3D(cloud[::stride], radii=0.0006,
                                      colors=(170, 170, 170)), static=True)
    for run in result.runs[:max_runs]:
        base = f"plan/run_{run.run}"
        finite = np.isfinite(run.trace_theta)
        for it in range(len(run.trace_theta)):
            rec.set_time("iteration", sequence=it)
            rec.log(f"{base}/contacts", rr.Points3D(run.trace_contacts[it], radii=0.004,
                                                    colors=FINGER_COLOURS))
            rec.log(f"curves/run_{run.run}/level", rr.Scalars(float(run.trace_level[it])))
            if finite[it]:
                rec.log(f"curves/run_{run.run}/theta", rr.Scalars(float(run.trace_theta[it])))
                rec.log(f"curves/run_{run.run}/q", rr.Scalars(float(run.trace_q[it])))
                rec.log(f"curves/run_{run.run}/r", rr.Scalars(float(run.trace_r[it])))
        ends = np.r_[np.flatnonzero(np.diff(run.trace_round)), len(run.trace_round) - 1]
        for k, hyp in enumerate(run.rounds):
            rec.set_time("iteration", sequence=int(ends[k]) if k < len(ends) else 0)
            label = "passed" if hyp.passed else hyp.reason
            rec.log(f"{base}/final", rr.Points3D(hyp.contacts, radii=0.006, colors=FINGER_COLOURS,
                                                 labels=[label] * 3))
            rec.log(f"{base}/info", rr.TextDocument(
                f"run {run.run} round {k}: {label}; theta {hyp.theta:.4f}, Q {hyp.q:.4f}, "
                f"R {hyp.r:.4f}, units {hyp.units.tolist()}"))
    rec.reset_time()


__all__ = ["log_plan"]
