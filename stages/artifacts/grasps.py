"""``grasps.h5`` (kind ``grasps``): planned grasps realized with the hand in pybullet.

Written by ``fgs realize``, read by ``fgs eval`` and ``fgs inspect``. Root attributes: the
provenance of :mod:`fgs.artifacts.core` (inputs: ``plans``, ``mesh``, ``hand`` and, when it was
read, ``reach``) plus

=====================  ======================================================================
``hand``               str, the hand's name
``link_names``         str, JSON list of the hand's URDF link names
``centroid``           (3,) float64 attribute, m: centre of mass used for Q
``torque_scale``       float, m: λ used for Q
``contact_model``      str: ``touch`` (realize.contact_point touch: the descent brings the
                       distal links' touching points onto the synthesized contacts),
                       ``sampled`` (also each finger's reach-sample contact point),
                       ``touch (no sampled points)`` (a pad_centre reach set) or
                       ``touch (reach set missing)`` (the plans' reach file is gone)
=====================  ======================================================================

One row per **run** (R runs) under ``runs/`` and one row per **attempt** (A attempts: the rounds
of all runs that were realized, in order) under ``attempts/``. Object frame; m, rad, s; normals
unit and **outward**; NaN where a pad does not touch. String datasets are UTF-8.

==============================  =============  =======  ========================================
``runs/chosen``                 (R,)           int64    index into attempts of the realized round,
                                                        -1 if none realized
``runs/rounds``                 (R,)           int64    plan rounds consumed (plan + realize)
``runs/time_s``                 (R,)           float64  planning + realization time of the run
``runs/n_attempts``             (R,)           int64    attempts of the run (they are consecutive)
``attempts/run``                (A,)           int64    the attempt's run
``attempts/round``              (A,)           int64    its round within the run's plan
``attempts/ok``                 (A,)           bool     realized collision-free apart from the pads
``attempts/reason``             (A,)           str      '' when ok, else why not
``attempts/stable``             (A,)           bool     ok and Q > 0 (only the pads touch)
``attempts/q``                  (A,)           float64  Q of the realized contacts (q_point, or
                                                        q_line with realize.contact_extent line)
``attempts/q_point``            (A,)           float64  Q with one point per pad, the
                                                        simulator's closest (optional; NaN)
``attempts/q_line``             (A,)           float64  Q with each pad's contact segment too
                                                        (optional; NaN: not computed, which with
                                                        realize.contact_extent point is where
                                                        q_point > 0: the line model is then
                                                        stable too, its contacts including the
                                                        point model's)
``attempts/contact_ends``       (A, 3, 2, 3)   float64  m, the ends of each pad's contact
                                                        segment (optional; NaN: not computed)
``attempts/max_penetration``    (A,)           float64  m, deepest link penetration
``attempts/touching``           (A,)           str      comma-separated links touching the object
``attempts/palm2obj``           (A, 4, 4)      float64  final palm pose
``attempts/joints``             (A, 8)         float64  final joints, rad (JOINT_NAMES order)
``attempts/contacts``           (A, 3, 3)      float64  realized contacts on the object, F1..F3
``attempts/normals``            (A, 3, 3)      float64  object normals there (outward)
``attempts/targets``            (A, 3, 3)      float64  synthesized contacts of the hypothesis
``attempts/target_normals``     (A, 3, 3)      float64  their outward normals
``attempts/local_points``      (A, 3, 3)      float64  m, distal-link frames: the finger points
                                                        meant to touch (NaN: pad-centre model)
``attempts/opened``             (A, 3)         float64  fraction each finger was opened (step 2)
``attempts/locked``             (A, 3)         bool     proximal locked by the TorqueSwitch (step 3)
``attempts/stage_joints``       (A, 4, 8)      float64  joints after align, open, close, descent
``attempts/stage_palm``         (A, 4, 4, 4)   float64  palm pose after each of those steps
``attempts/time_s``             (A,)           float64  realization time of the attempt
``attempts/error_indptr``       (A+1,)         int64    CSR into error: the descent trace of
                                                        attempt a is error[indptr[a]:indptr[a+1]]
``attempts/error``              (E,)           float64  m, mean contact error per descent
                                                        iteration (paper Fig. 13 right)
==============================  =============  =======  ========================================

Optional group ``hold/`` (written by ``fgs realize --hold``; H = runs tested), attribute
``config`` (JSON of :class:`fgs.realize.hold.HoldConfig`), ``directions`` (JSON list):

==============================  =============  =======  ========================================
``hold/run``                    (H,)           int64    the tested run
``hold/held``                   (H, 6)         bool     held with gravity along +x,-x,+y,-y,+z,-z
``hold/shift``                  (H, 6)         float64  m, object displacement at the end
``hold/turn``                   (H, 6)         float64  rad, object rotation at the end
``hold/fingers``                (H,)           int64    fingers touching the object after the
                                                        squeeze (-1 unknown; optional)
==============================  =============  =======  ========================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from fgs.artifacts.core import (
    Provenance,
    attr_str,
    open_artifact,
    read_array,
    read_strings,
    require,
    write_array,
    write_artifact,
)
from fgs.realize.core import Realization, RunResult

KIND = "grasps"
SCHEMA_VERSION = 1

_FLOAT = ("q", "max_penetration", "time_s")
_ARRAYS = ("palm2obj", "joints", "contacts", "normals", "targets", "target_normals", "opened",
           "stage_joints", "stage_palm")


@dataclass(frozen=True)
class GraspSet:
    """Every run of a ``fgs realize``: ``runs``, the hand's name and link names, and the
    centre of mass (3,) m and torque scale λ m used for Q."""

    runs: tuple[RunResult, ...]
    hand: str
    link_names: tuple[str, ...]
    centroid: np.ndarray
    torque_scale: float
    contact_model: str = "touch"
    #: dynamic hold tests of some runs (:class:`fgs.realize.hold.HoldResult`), and their config
    holds: tuple = ()
    hold_config: dict | None = None

    @property
    def stable(self) -> np.ndarray:
        return np.array([r.stable for r in self.runs], bool)

    @property
    def rounds(self) -> np.ndarray:
        return np.array([r.rounds for r in self.runs], np.int64)

    @property
    def times(self) -> np.ndarray:
        return np.array([r.time_s for r in self.runs], float)


def write(path: str | Path, grasps: GraspSet, provenance: Provenance) -> Path:
    """Write ``grasps`` atomically to ``path``."""
    attempts = [a for r in grasps.runs for a in r.attempts]
    run_of = np.concatenate([np.full(len(r.attempts), i, np.int64)
                             for i, r in enumerate(grasps.runs)] or [np.zeros(0, np.int64)])
    offsets = np.cumsum([0] + [len(r.attempts) for r in grasps.runs])

    def fill(f: h5py.File) -> None:
        f.attrs["hand"] = grasps.hand
        f.attrs["link_names"] = json.dumps(list(grasps.link_names))
        f.attrs["centroid"] = np.asarray(grasps.centroid, dtype=float)
        f.attrs["torque_scale"] = float(grasps.torque_scale)
        f.attrs["contact_model"] = grasps.contact_model
        runs = f.create_group("runs")
        write_array(runs, "chosen", np.array(
            [offsets[i] + r.chosen if r.chosen >= 0 else -1 for i, r in enumerate(grasps.runs)],
            np.int64))
        write_array(runs, "rounds", grasps.rounds)
        write_array(runs, "time_s", grasps.times, unit="s")
        write_array(runs, "n_attempts", np.diff(offsets).astype(np.int64))
        g = f.create_group("attempts")
        write_array(g, "run", run_of)
        write_array(g, "round", np.array([a.round for a in attempts], np.int64))
        write_array(g, "ok", np.array([a.ok for a in attempts], bool))
        write_array(g, "stable", np.array([a.stable for a in attempts], bool))
        str_dt = h5py.string_dtype("utf-8")
        g.create_dataset("reason", data=[a.reason for a in attempts], dtype=str_dt)
        g.create_dataset("touching", data=[",".join(a.touching) for a in attempts], dtype=str_dt)
        for name in _FLOAT:
            write_array(g, name, np.array([getattr(a, name) for a in attempts], float))
        nj = len(attempts[0].joints) if attempts else 8
        for name in _ARRAYS:
            shape = {"palm2obj": (4, 4), "joints": (nj,), "opened": (3,),
                     "stage_joints": (4, nj), "stage_palm": (4, 4, 4)}.get(name, (3, 3))
            data = np.array([getattr(a, name) for a in attempts], float).reshape((-1,) + shape)
            write_array(g, name, data, frame="object")
        write_array(g, "local_points", np.array(
            [np.full((3, 3), np.nan) if a.local_points is None else a.local_points
             for a in attempts], float).reshape(-1, 3, 3), unit="m", frame="distal link")
        write_array(g, "q_point", np.array([a.q_point for a in attempts], float))
        write_array(g, "q_line", np.array([a.q_line for a in attempts], float))
        write_array(g, "contact_ends", np.array([a.contact_ends for a in attempts], float)
                    .reshape(-1, 3, 2, 3), unit="m", frame="object")
        write_array(g, "locked", np.array([a.locked for a in attempts], bool).reshape(-1, 3))
        lengths = [len(a.error_trace) for a in attempts]
        write_array(g, "error_indptr", np.cumsum([0] + lengths).astype(np.int64))
        write_array(g, "error", np.concatenate([a.error_trace for a in attempts] or [np.zeros(0)]),
                    unit="m")
        if grasps.hold_config is not None:
            _write_holds(f, grasps)

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def _write_holds(f: h5py.File, grasps: GraspSet) -> None:
    from fgs.realize.hold import DIRECTIONS

    h = f.create_group("hold")
    h.attrs["config"] = json.dumps(grasps.hold_config, sort_keys=True)
    h.attrs["directions"] = json.dumps(list(DIRECTIONS))
    res = grasps.holds
    write_array(h, "run", np.array([r.run for r in res], np.int64))
    write_array(h, "held", np.array([r.held for r in res], bool).reshape(-1, 6))
    write_array(h, "shift", np.array([r.shift for r in res], float).reshape(-1, 6), unit="m")
    write_array(h, "turn", np.array([r.turn for r in res], float).reshape(-1, 6), unit="rad")
    write_array(h, "fingers", np.array([r.fingers for r in res], np.int64))


def _read_holds(f: h5py.File, n_runs: int) -> tuple[tuple, dict | None]:
    from fgs.realize.hold import HoldResult

    if "hold" not in f:
        return (), None
    h, where = f["hold"], f"{f.filename}: /hold"
    run = require(read_array(h, "run", np.int64), f"{where}/run", (None,), index_range=(0, n_runs))
    held = require(read_array(h, "held", bool), f"{where}/held", (len(run), 6))
    shift = require(read_array(h, "shift", float), f"{where}/shift", (len(run), 6))
    turn = require(read_array(h, "turn", float), f"{where}/turn", (len(run), 6))
    fingers = (require(read_array(h, "fingers", np.int64), f"{where}/fingers", (len(run),),
                       index_range=(-1, 4))
               if "fingers" in h else np.full(len(run), -1, np.int64))
    res = tuple(HoldResult(int(run[k]), held[k], shift[k], turn[k], int(fingers[k]))
                for k in range(len(run)))
    return res, json.loads(attr_str(h.attrs, "config", "{}"))


def holds_of(path: str | Path) -> dict[int, dict]:
    """run index -> hold result dict (``HoldResult.to_dict`` plus the test's config)."""
    grasps, _ = read(path, check_fresh=False)
    return {r.run: {**r.to_dict(), "config": grasps.hold_config} for r in grasps.holds}


def read(path: str | Path, *, check_fresh: bool = True) -> tuple[GraspSet, Provenance]:
    """``(GraspSet, Provenance)`` of a grasps artifact (kind/version/freshness checked)."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        runs_g, g = f["runs"], f["attempts"]
        chosen = read_array(runs_g, "chosen")
        rounds = read_array(runs_g, "rounds")
        times = read_array(runs_g, "time_s")
        n_att = read_array(runs_g, "n_attempts")
        cols = {name: read_array(g, name) for name in _FLOAT + _ARRAYS}
        ok, stable = read_array(g, "ok"), read_array(g, "stable")
        locked, rnd = read_array(g, "locked"), read_array(g, "round")
        reason, touching = read_strings(g, "reason"), read_strings(g, "touching")
        indptr, error = read_array(g, "error_indptr"), read_array(g, "error")
        local = (read_array(g, "local_points", float) if "local_points" in g
                 else np.full((len(ok), 3, 3), np.nan))
        q_point, q_line = (require(read_array(g, k, float), f"{f.filename}: /attempts/{k}",
                                   (len(ok),)) if k in g else np.full(len(ok), np.nan)
                           for k in ("q_point", "q_line"))
        ends = (require(read_array(g, "contact_ends", float), f"{f.filename}: "
                        "/attempts/contact_ends", (len(ok), 3, 2, 3))
                if "contact_ends" in g else np.full((len(ok), 3, 2, 3), np.nan))
        attempts = [
            Realization(
                ok=bool(ok[a]), reason=reason[a], palm2obj=cols["palm2obj"][a],
                joints=cols["joints"][a], contacts=cols["contacts"][a], normals=cols["normals"][a],
                touching=tuple(t for t in touching[a].split(",") if t),
                max_penetration=float(cols["max_penetration"][a]), q=float(cols["q"][a]),
                stable=bool(stable[a]), opened=cols["opened"][a], locked=locked[a],
                error_trace=error[indptr[a]:indptr[a + 1]], stage_joints=cols["stage_joints"][a],
                stage_palm=cols["stage_palm"][a], time_s=float(cols["time_s"][a]),
                round=int(rnd[a]), targets=cols["targets"][a],
                target_normals=cols["target_normals"][a],
                local_points=local[a] if np.isfinite(local[a]).all() else None,
                q_point=float(q_point[a]), q_line=float(q_line[a]), contact_ends=ends[a],
            )
            for a in range(len(ok))
        ]
        offsets = np.cumsum(np.concatenate([[0], n_att]))
        runs = []
        for i in range(len(chosen)):
            own = attempts[offsets[i]:offsets[i + 1]]
            runs.append(RunResult(
                attempts=tuple(own), attempted_rounds=tuple(a.round for a in own),
                chosen=int(chosen[i] - offsets[i]) if chosen[i] >= 0 else -1,
                rounds=int(rounds[i]), time_s=float(times[i])))
        holds, hold_config = _read_holds(f, len(chosen))
        grasps = GraspSet(
            runs=tuple(runs), hand=attr_str(f.attrs, "hand"), holds=holds, hold_config=hold_config,
            link_names=tuple(json.loads(attr_str(f.attrs, "link_names", "[]"))),
            centroid=np.asarray(f.attrs.get("centroid", np.zeros(3)), dtype=float),
            torque_scale=float(f.attrs.get("torque_scale", 1.0)),
            contact_model=attr_str(f.attrs, "contact_model", "touch"),
        )
    return grasps, prov


def summary(path: str | Path) -> dict:
    """``runs``, ``stable_rate`` (and ``stable_rate_point`` / ``stable_rate_line``: with one
    point per pad / with the pads' contact segments), ``distinct_stable`` (stable runs that
    end in the same grasp counted once, :mod:`fgs.realize.distinct`), ``realized_rate``,
    ``rounds_mean``, ``time_per_round_s``, ``realize_time_per_attempt_s``,
    ``contact_error_m_median`` (final descent error of the realized runs) and
    ``failure_reasons`` (attempts per REASONS category)."""
    grasps, prov = read(path, check_fresh=False)
    runs = grasps.runs
    n = len(runs)
    rounds = grasps.rounds
    reasons: dict[str, int] = {}
    for r in runs:
        if not r.attempts:
            reasons["no hypothesis passed the plan"] = reasons.get("no hypothesis passed the plan", 0) + 1
        for a in r.attempts:
            if a.reason:
                key = a.reason.split(":")[0]
                reasons[key] = reasons.get(key, 0) + 1
    stable = grasps.stable
    realized = np.array([r.chosen >= 0 for r in runs], bool)
    from fgs.realize.distinct import count_distinct

    finals = [r.final for r in runs if r.stable]
    distinct = count_distinct(np.array([a.palm2obj for a in finals]).reshape(-1, 4, 4),
                              np.array([a.joints for a in finals]) if finals else np.zeros((0, 8)))
    final_err = [float(r.final.error_trace[-1]) for r in runs
                 if r.final is not None and len(r.final.error_trace)]
    return {
        "object": prov.object.get("name", ""),
        "hand": grasps.hand,
        "contact_model": grasps.contact_model,
        "runs": n,
        "stable_rate": float(stable.mean()) if n else 0.0,
        # the same runs with one point per pad and with the pads' segments (NaN: not recorded)
        **{f"stable_rate_{m}": _model_rate(runs, m) for m in ("point", "line")},
        "distinct_stable": distinct,
        "realized_rate": float(realized.mean()) if n else 0.0,
        "rounds_mean": float(rounds.mean()) if n else 0.0,
        "time_per_round_s": float(grasps.times.sum() / max(rounds.sum(), 1)),
        "realize_time_per_attempt_s": float(np.mean([a.time_s for r in runs for a in r.attempts]))
        if any(r.attempts for r in runs) else 0.0,
        "contact_error_m_median": float(np.median(final_err)) if final_err else float("nan"),
        "failure_reasons": reasons,
        **_hold_summary(grasps),
    }


def _model_rate(runs, model: str) -> float:
    """Share of ``runs`` whose realized grasp is stable with Q of the contact model ``model``
    (point or line; :meth:`Realization.stable_with`); NaN when a grasp did not record it (an
    older file)."""
    says = [False if r.final is None else r.final.stable_with(model) for r in runs]
    if not says or None in says:
        return float("nan")
    return float(np.mean(says))


def _hold_summary(grasps: GraspSet) -> dict:
    """``hold_tested``, ``hold_rate`` and ``hold_directions`` when a hold test was run."""
    if grasps.hold_config is None:
        return {}
    from fgs.realize.hold import DIRECTIONS, hold_rates

    rates = hold_rates(list(grasps.holds))
    return {"hold_tested": len(grasps.holds), "hold_rate": rates["hold"],
            "hold_directions": {d: rates[d] for d in DIRECTIONS}}
