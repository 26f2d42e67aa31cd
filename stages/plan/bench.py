"""Benchmark of ``fgs plan``: time per round, success rate and rounds for every demo object ×
{r1, r2}, the three search methods side by side (target: median time per round ≤ 0.1 s), and
with each multilevel run's grasp realized on the true mesh (plan + realize per round, the
Fig. 6 protocol: ``eval.runs`` runs per row; target ≤ 0.1 s).

Everything is built in memory with the cores (extract → hierarchy; a reach set of moderate K),
so the benchmark needs only the demo objects. ``python -m fgs.plan.bench [--quick]``.
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

from fgs.config import PipelineConfig, load_config
from fgs.errors import FgsError
from fgs.hand import load_hand
from fgs.hierarchy.core import build_hierarchy
from fgs.plan.checks import FinalCheck
from fgs.plan.core import make_space, plan
from fgs.plan.search import METHODS
from fgs.reach.core import build_reach_set
from fgs.reach.query import ReachIndex
from fgs.rng import run_rng

log = logging.getLogger(__name__)

TARGET_S = 0.1


def build_spaces(cfg: PipelineConfig, objects, sizes):
    """``{(object, size): (hierarchy, cloud points, their normals)}`` built with the cores
    (skips failures)."""
    from fgs.extract.pipeline import run_extract

    out = {}
    for name in objects:
        for size in sizes:
            label, radius = cfg.fingertip_radius(size)
            try:
                space, _ = run_extract(cfg, name, radius, label)
            except FgsError as exc:  # a missing demo object is skipped, not fatal
                log.warning("bench: %s %s skipped: %s", name, size, exc)
                continue
            tree = build_hierarchy(space.unit_positions, space.unit_normals, space.centroid,
                                   space.object_radius, cfg.hierarchy)
            out[(name, size)] = (tree, space.points, space.normals, space.centroid,
                                 space.object_radius)
    return out


def build_reach(cfg: PipelineConfig, samples: int):
    hand = load_hand(cfg.reach.hand)
    rc = dataclasses.replace(cfg.reach, samples=samples, batch=min(samples, cfg.reach.batch))
    reach_set = build_reach_set(hand, rc, run_rng(cfg.seed, "reach", 0))
    return hand, reach_set, ReachIndex(reach_set)


def plan_space(cfg: PipelineConfig, tree, points, normals, hand, reach_set, index, method: str,
               runs: int, calls: list | None = None, **changes):
    pc = dataclasses.replace(cfg.plan, runs=runs, **changes)
    # with the cloud's normals, as `fgs plan` builds it: the touch check and the surface
    # clearance of check (c) need them
    check = FinalCheck.from_config(reach_set, hand, points, pc, cfg.quality, index=index,
                                   normals=normals)
    space = make_space(tree, index, pc, cfg.quality, points, check=check)
    if calls is not None:  # record the batches the planner hands the fit
        fit = check.fit

        def recording(contacts, normals_out, best=True):
            calls.append((np.array(contacts), np.array(normals_out)))
            return fit(contacts, normals_out, best=best)

        check.fit = recording
    t0 = time.perf_counter()
    result = plan(space, check, pc, cfg.seed, method=method)
    return result, time.perf_counter() - t0


def plan_and_realize(cfg: PipelineConfig, name: str, hand, result, centroid, radius) -> float:
    """s per round of planning and realizing ``result``'s runs (each run's passing hypothesis
    executed on the true mesh, as ``fgs eval table`` does): the planning time of every round
    plus each realization, over the rounds (the Fig. 6 figure)."""
    from fgs.hand.urdf import write_urdf
    from fgs.objects.catalogue import resolve_object
    from fgs.objects.load import load_object
    from fgs.realize.core import hypotheses_of, realize_run
    from fgs.realize.handspec import from_hand_model
    from fgs.realize.sim import Simulator
    from fgs.realize.surface import SurfaceNormals, quality_function

    src = resolve_object(cfg, name)
    geom = load_object(src.path, src.scale)
    spec = from_hand_model(hand)
    quality = quality_function(centroid, radius, cfg.quality.friction, cfg.quality.cone_edges)
    normals = SurfaceNormals(geom.vertices, geom.faces)
    total = sum(r.time_s for r in result.runs)
    rounds = sum(len(r.rounds) for r in result.runs)
    with tempfile.TemporaryDirectory() as tmp:
        urdf = write_urdf(hand, Path(tmp) / "hand.urdf")
        with Simulator(urdf, hand.joint_names, geom.vertices, geom.faces) as sim:
            for run in result.runs:
                if run.success:
                    hyps, n, t = hypotheses_of(run)
                    t0 = time.perf_counter()
                    realize_run(sim, spec, hyps, cfg.realize, quality, normals, rounds_total=n,
                                plan_time_total=t)
                    total += time.perf_counter() - t0
    return total / rounds


FIT_TARGET_MS = 2.0
#: a batch is timed this many times and the fastest counts: one call on a shared machine
#: varied by +-25 %
FIT_REPEATS = 5


def _best_ms(call, n: int) -> float:
    """ms per hypothesis of the fastest of FIT_REPEATS calls of ``call`` on ``n`` hypotheses."""
    best = np.inf
    for _ in range(FIT_REPEATS):
        t0 = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best / n


def fit_rows(cfg: PipelineConfig, spaces, hand, reach_set, index, quick: bool) -> list[dict]:
    """The kinematic fit alone: time per hypothesis (fastest of FIT_REPEATS calls) on the first
    batch the planner handed it (20 runs' first round candidates on the bunny, or the first
    space), on the hypotheses the runs' rounds ended with (a smaller batch) and, unless quick,
    on the first batch of the Fig. 6 protocol (``eval.runs`` runs in lockstep); and its
    errors."""
    # bunny r1 first, else the first space whose runs hand the fit something (a space without
    # force closure runs no rounds)
    keys = sorted(spaces, key=lambda k: k != ("bunny", "r1"))
    for key in keys:
        tree, points, normals, *_ = spaces[key]
        calls: list = []
        result, _ = plan_space(cfg, tree, points, normals, hand, reach_set, index, "multilevel",
                               4 if quick else 20, calls=calls, max_rounds=10)
        hyps = [h for r in result.runs for h in r.rounds]
        if hyps:
            break
    else:
        return []
    contacts = np.array([h.contacts for h in hyps])
    contact_normals = np.array([h.contact_normals for h in hyps])
    check = FinalCheck.from_config(reach_set, hand, points, cfg.plan, cfg.quality, index=index,
                                   normals=normals)
    fit = check.fit(contacts, contact_normals)
    ms = _best_ms(lambda: check.fit(contacts, contact_normals), len(hyps))
    passed = np.array([h.passed for h in hyps])
    name = f"{key[0]} {key[1]}"
    # The planner's own first batch: every run's round candidates at once.
    first_c, first_n = calls[0]
    ms_first = _best_ms(lambda: check.fit(first_c, first_n, best=False), len(first_c))
    rows = [{"name": f"fit: time per hypothesis ({cfg.plan.fit_seeds} seeds, the planner's "
                     f"first batch: {len(first_c)} hypotheses, {name})",
             "value": round(ms_first, 3), "unit": "ms", "target": f"<= {FIT_TARGET_MS}",
             "ok": ms_first <= FIT_TARGET_MS},
            {"name": f"fit: time per hypothesis ({cfg.plan.fit_seeds} seeds, the {len(hyps)} "
                     f"hypotheses the runs ended their rounds with, {name})",
             "value": round(ms, 3), "unit": "ms"}]
    if not quick:
        # The Fig. 6 protocol's first batch (eval.runs runs in lockstep, as the table plans):
        # larger, so numpy's per-call cost weighs less per hypothesis.
        calls = []
        plan_space(cfg, tree, points, normals, hand, reach_set, index, "multilevel",
                   cfg.eval.runs, calls=calls, max_rounds=1)
        if calls:
            big_c, big_n = calls[0]
            ms_big = _best_ms(lambda: check.fit(big_c, big_n, best=False), len(big_c))
            rows.append({"name": f"fit: time per hypothesis ({cfg.plan.fit_seeds} seeds, the "
                                 f"Fig. 6 protocol's first batch: {cfg.eval.runs} runs, "
                                 f"{len(big_c)} hypotheses, {name})",
                         "value": round(ms_big, 3), "unit": "ms"})
    if passed.any():
        rows += [
            {"name": f"fit: median worst-finger position error of passing hypotheses ({name})",
             "value": round(1e3 * float(np.median(fit.position_error[passed].max(1))), 3),
             "unit": "mm"},
            {"name": f"fit: median worst-finger normal error of passing hypotheses ({name})",
             "value": round(float(np.degrees(np.median(fit.normal_error[passed].max(1)))), 2),
             "unit": "deg"}]
    return rows


def run(quick: bool = False) -> list[dict]:
    cfg = load_config()
    objects = list(cfg.objects) if not quick else ["bunny", "milk_box"]
    sizes = ["r1", "r2"] if not quick else ["r2"]
    runs = 10 if not quick else 4
    # A space where the hand finds nothing would spend plan.max_rounds (100) rounds per run; 10
    # bound the time of the flat and random searches.
    max_rounds = 10
    # The multilevel search runs the Fig. 6 protocol (eval.runs runs in lockstep, the plan's
    # round bound): its time per round is the table's, which a group of 10 runs, paying
    # numpy's per-call cost on fewer problems, would overstate (0.22 s against 0.05 s).
    protocol = {"multilevel": (cfg.eval.runs, cfg.plan.max_rounds)} if not quick else {}
    hand, reach_set, index = build_reach(cfg, 100_000 if not quick else 30_000)
    spaces = build_spaces(cfg, objects, sizes)
    rows: list[dict] = []
    per_round: dict[str, list[float]] = {m: [] for m in METHODS}
    with_realize: list[float] = []
    for (name, size), (tree, points, normals, centroid, radius) in spaces.items():
        for method in METHODS:
            n_runs, bound = protocol.get(method, (runs, max_rounds))
            result, wall = plan_space(cfg, tree, points, normals, hand, reach_set, index, method,
                                      n_runs, max_rounds=bound)
            per_round[method].append(result.time_per_round_s)
            if method == "multilevel" and any(r.success for r in result.runs):
                t = plan_and_realize(cfg, name, hand, result, centroid, radius)
                with_realize.append(t)
                rows.append({"name": f"plan + realize {name} {size}: time per round",
                             "value": round(t, 4), "unit": "s", "runs": n_runs})
            log.info("plan bench %s %s %s: %.3f s/round, success %.2f, rounds %.2f (%.1f s)",
                     name, size, method, result.time_per_round_s, result.success_rate,
                     result.rounds_mean, wall)
            rows.append({
                "name": f"plan {name} {size} {method}: time per round",
                "value": round(result.time_per_round_s, 4), "unit": "s",
                "units": result.units, "runs": n_runs,
                "success_rate": round(result.success_rate, 3),
                "rounds_mean": round(result.rounds_mean, 2),
                "wall_s": round(wall, 2), "reach_samples": reach_set.n_samples,
                "max_rounds": bound,
            })
    rows += fit_rows(cfg, spaces, hand, reach_set, index, quick)
    if with_realize:
        med = float(np.median(with_realize))
        rows.append({"name": "plan + realize: median time per round over the objects x sizes "
                             f"with a grasp ({len(with_realize)}), multilevel",
                     "value": round(med, 4), "unit": "s", "target": f"<= {TARGET_S}",
                     "ok": med <= TARGET_S})
    for method in METHODS:
        # a space without force closure runs no rounds (NaN): it has no time per round
        searched = [t for t in per_round[method] if np.isfinite(t)]
        if searched:
            med = float(np.median(searched))
            row = {"name": f"plan {method}: median time per round over the objects x sizes "
                           f"searched ({len(searched)} of {len(per_round[method])})",
                   "value": round(med, 4), "unit": "s"}
            if method == "multilevel":
                row.update(target=f"<= {TARGET_S}", ok=med <= TARGET_S)
            rows.append(row)
    return rows


if __name__ == "__main__":
    import sys

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for r in run(quick="--quick" in sys.argv):
        print(r)
