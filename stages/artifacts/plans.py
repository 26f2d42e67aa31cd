"""``plans.h5`` (kind ``plans``): the grasp hypotheses of ``fgs plan``, every round of every run.

Written by ``fgs plan``, read by ``fgs realize`` and ``fgs eval``. Root attributes: the
provenance of :mod:`fgs.artifacts.core` (inputs with roles ``hierarchy`` and ``reach``; config
sections ``plan`` and ``quality``; the hierarchy's ``object`` dict) plus

==============  ================================================================================
``method``      str, ``multilevel``, ``flat`` or ``random``
``levels``      int, hierarchy levels searched
``units``       int, fingertip units (level-0 nodes) of the hierarchy searched
``searched``    str, ``units``, or ``units+reserve``: no grasp of the units passed the final
                check, and the hierarchy's ``widened/`` one (the units, then the reserve) was
                searched; unit ids then index its level 0 (absent before it existed: ``units``)
==============  ================================================================================

Ragged per-run data are flat arrays with CSR offsets. Object frame; lengths m, angles rad;
finger order F1, F2, F3 (F3 the opposing thumb). R runs, N rounds in all, T trace entries.

==========================  ============  =======  ================================================
``runs/run``                (R,)          int64    run index i (its generator: run_rng(seed, "plan", i))
``runs/success``            (R,)          bool     a round's hypothesis passed the final checks
``runs/reason``             (R,)          str      '' on success, else why the run failed
``runs/time_s``             (R,)          float64  wall time of the run's rounds, s
``runs/evaluations``        (R,)          int64    Θ computed (not remembered), the run's share
``runs/rounds_indptr``      (R+1,)        int64    the run's rounds are rounds[indptr[i]:indptr[i+1]]
``runs/trace_indptr``       (R+1,)        int64    the run's trace entries, likewise
``rounds/units``            (N, 3)        int64    unit ids (level 0 of the hierarchy)
``rounds/contacts``         (N, 3, 3)     float64  contact points, m
``rounds/contact_normals``  (N, 3, 3)     float64  object normals there, unit, **outward**
``rounds/theta|q|r``        (N,)          float64  Θ = Q − βR, Q = ε, R (reachability residual)
``rounds/sample``           (N,)          int64    nearest reachability sample (−1: none)
``rounds/palm2obj``         (N, 4, 4)     float64  the final check's palm pose (the fit's)
``rounds/joints``           (N, 8)        float64  its joints, rad (fgs.hand.JOINT_NAMES)
``rounds/penetration``      (N,)          float64  deepest cloud point inside a checked link, m
                                                   (a link measured to the surface between the
                                                   points: its deepest overlap with a point's
                                                   tangent disc, up to the cloud's spacing)
``rounds/reason``           (N,)          str      '' passed, else ``no_force_closure``,
                                                   ``residual``, ``fit`` or ``collision``
``rounds/fit_position_error`` (N, 3)      float64  per finger, posed surface point to contact, m
``rounds/fit_normal_error`` (N, 3)        float64  per finger, surface normal to inward normal, rad
``rounds/local_points``     (N, 3, 3)     float64  where each finger touches, distal link frame, m
                                                   (NaN: unknown; realize then takes the reach
                                                   sample's point)
``rounds/local_normals``    (N, 3, 3)     float64  the finger surface normal there, unit
``rounds/on_tip``           (N, 3)        bool     the touching point is on the tip round
``rounds/q_fit``            (N,)          float64  Q at the posed fingers' contacts
``rounds/observed_gap``     (N, 3)        float64  per finger, its touching point to the nearest
                                                   cloud point, m (schema 3; NaN from schema 2)
``rounds/contact_observed`` (N, 3)        bool     that gap ≤ ``plan.observed_distance``: the
                                                   contact lies on observed surface (schema 3;
                                                   False = unknown from schema 2)
``rounds/checked``          (N, 7)        int64    the hypotheses the round's final check judged,
                                                   by verdict (attribute ``columns``: '' = passed,
                                                   then the reasons above and ``touch``,
                                                   ``unseen``): every candidate and finger
                                                   assignment tried (schema 4; −1 from schema
                                                   2–3: not recorded)
``rounds/time_s``           (N,)          float64  the round's share of wall time, s
``trace/theta|q|r``         (T,)          float64  Θ, Q, R of the current grasp per iteration
                                                   (−inf / 0 / inf for an inadmissible grasp)
``trace/level``             (T,)          int64    hierarchy level of the iteration
``trace/round``             (T,)          int64    round of the run the iteration belongs to
``trace/contacts``          (T, 3, 3)     float32  the current grasp's (representative) contacts, m
==========================  ============  =======  ================================================
"""

from __future__ import annotations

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
    require_attrs,
    write_array,
    write_artifact,
)
from fgs.errors import ArtifactError
from fgs.plan.checks import REASONS
from fgs.plan.core import Hypothesis, PlanResult, RunResult, verdict_totals

KIND = "plans"
SCHEMA_VERSION = 4
#: versions read: 2 lacks the observed-surface record (read as NaN / False), 2 and 3 the
#: verdicts of every hypothesis checked (read as −1)
READ_VERSIONS = (2, 3, 4)

_ROUND_FLOATS = ("theta", "q", "r", "penetration", "time_s", "q_fit")
#: per-round arrays of the fit: name -> per-round shape
_ROUND_FIT = {"fit_position_error": (3,), "fit_normal_error": (3,), "local_points": (3, 3),
              "local_normals": (3, 3)}
_TRACE = ("theta", "q", "r")


def _strings(group: h5py.Group, name: str, values: list[str]) -> None:
    group.create_dataset(name, data=np.array(values, dtype=object), dtype=h5py.string_dtype())


def write(path: str | Path, result: PlanResult, provenance: Provenance) -> Path:
    """Write ``result`` atomically to ``path``."""
    runs = result.runs
    rounds = [h for r in runs for h in r.rounds]

    def fill(f: h5py.File) -> None:
        f.attrs["method"] = result.method
        f.attrs["levels"] = int(result.levels)
        f.attrs["units"] = int(result.units)
        f.attrs["searched"] = result.searched
        g = f.create_group("runs")
        write_array(g, "run", np.array([r.run for r in runs], dtype=np.int64))
        write_array(g, "success", np.array([r.success for r in runs], dtype=bool))
        _strings(g, "reason", [r.reason for r in runs])
        write_array(g, "time_s", np.array([r.time_s for r in runs], dtype=float), unit="s")
        write_array(g, "evaluations", np.array([r.evaluations for r in runs], dtype=np.int64))
        write_array(g, "rounds_indptr", np.r_[0, np.cumsum([len(r.rounds) for r in runs])]
                    .astype(np.int64))
        write_array(g, "trace_indptr", np.r_[0, np.cumsum([len(r.trace_theta) for r in runs])]
                    .astype(np.int64))
        h = f.create_group("rounds")
        n = len(rounds)
        write_array(h, "units", np.array([x.units for x in rounds], dtype=np.int64).reshape(n, 3))
        write_array(h, "contacts", np.array([x.contacts for x in rounds]).reshape(n, 3, 3),
                    unit="m", frame="object")
        write_array(h, "contact_normals",
                    np.array([x.contact_normals for x in rounds]).reshape(n, 3, 3),
                    frame="object", doc="unit, outward")
        for name in _ROUND_FLOATS:
            write_array(h, name, np.array([getattr(x, name) for x in rounds], dtype=float))
        write_array(h, "sample", np.array([x.sample for x in rounds], dtype=np.int64))
        write_array(h, "palm2obj", np.array([x.palm2obj for x in rounds]).reshape(n, 4, 4),
                    doc="palm frame -> object frame")
        write_array(h, "joints", np.array([x.joints for x in rounds]).reshape(n, 8), unit="rad")
        _strings(h, "reason", [x.reason for x in rounds])
        for name, shape in _ROUND_FIT.items():
            write_array(h, name, np.array([getattr(x, name) for x in rounds], dtype=float)
                        .reshape((n, *shape)))
        write_array(h, "on_tip", np.array([x.on_tip for x in rounds], dtype=bool).reshape(n, 3))
        write_array(h, "observed_gap", np.array([x.observed_gap for x in rounds], dtype=float)
                    .reshape(n, 3), unit="m")
        write_array(h, "contact_observed", np.array([x.contact_observed for x in rounds],
                                                    dtype=bool).reshape(n, 3))
        write_array(h, "checked", np.array([x.checked for x in rounds], dtype=np.int64)
                    .reshape(n, len(REASONS)), columns=list(REASONS),
                    doc="hypotheses judged by the round's final check, by verdict")
        t = f.create_group("trace")
        for name in _TRACE:
            write_array(t, name, np.concatenate([getattr(r, f"trace_{name}") for r in runs])
                        if runs else np.zeros(0))
        write_array(t, "level", np.concatenate([r.trace_level for r in runs]).astype(np.int64)
                    if runs else np.zeros(0, np.int64))
        write_array(t, "round", np.concatenate([r.trace_round for r in runs]).astype(np.int64)
                    if runs else np.zeros(0, np.int64))
        write_array(t, "contacts", np.concatenate([r.trace_contacts for r in runs])
                    .astype(np.float32) if runs else np.zeros((0, 3, 3), np.float32),
                    unit="m", frame="object")

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def _check_rounds(rd: dict, reasons: list, rounds_ptr: np.ndarray, trace_ptr: np.ndarray,
                  n_units: int, path: str) -> None:
    """Shapes, finite poses and unit ids in range: realize executes what it reads here."""
    n = len(rd["units"])
    where = f"{path}: /rounds"
    require(rd["units"], f"{where}/units", (n, 3), index_range=(0, max(n_units, 1)))
    require(rd["contacts"], f"{where}/contacts", (n, 3, 3), finite=True)
    require(rd["contact_normals"], f"{where}/contact_normals", (n, 3, 3), finite=True)
    require(rd["palm2obj"], f"{where}/palm2obj", (n, 4, 4), finite=True)
    require(rd["joints"], f"{where}/joints", (n, None), finite=True)
    for name in ("sample", *_ROUND_FLOATS):
        require(rd[name], f"{where}/{name}", (n,))
    for name, shape in _ROUND_FIT.items():
        require(rd[name], f"{where}/{name}", (n, *shape))
    require(rd["on_tip"], f"{where}/on_tip", (n, 3))
    if len(reasons) != n:
        raise ArtifactError(f"{where}/reason has {len(reasons)} entries, expected {n}")
    for name, ptr in (("rounds_indptr", rounds_ptr), ("trace_indptr", trace_ptr)):
        if len(ptr) == 0 or ptr[0] != 0 or (np.diff(ptr) < 0).any():
            raise ArtifactError(f"{path}: /runs/{name} is not a row-pointer array")
    if rounds_ptr[-1] != n:
        raise ArtifactError(f"{path}: /runs/rounds_indptr ends at {rounds_ptr[-1]}, expected {n}")


def _columns(ds: h5py.Dataset) -> list[str]:
    """The verdict names of ``rounds/checked`` (its attribute ``columns``), as str."""
    return [c.decode() if isinstance(c, bytes) else str(c)
            for c in np.atleast_1d(ds.attrs["columns"])]


def _read_checked(h: h5py.Group, n: int, version: int, path: str) -> np.ndarray:
    """``(n, len(REASONS))`` the rounds' verdict counts, their columns in the order of
    :data:`fgs.plan.checks.REASONS` (−1 before schema 4, and in a round that did not record
    them: not recorded)."""
    if version < 4:
        return np.full((n, len(REASONS)), -1, np.int64)
    where = f"{path}: /rounds/checked"
    raw = read_array(h, "checked")
    if "columns" not in h["checked"].attrs:
        raise ArtifactError(f"{where} has no attribute 'columns' (its verdicts' names)")
    columns = _columns(h["checked"])
    if sorted(columns) != sorted(REASONS):
        raise ArtifactError(f"{where} has verdict columns {columns}, expected each of "
                            f"{list(REASONS)} once")
    require(raw, where, (n, len(columns)))
    if raw.dtype.kind not in "iu" or (raw.size and raw.min() < -1):
        raise ArtifactError(f"{where} holds {raw.dtype} values down to "
                            f"{raw.min() if raw.size else 0}, expected counts ≥ 0 (−1: not "
                            "recorded)")
    if ((raw < 0).any(1) & (raw >= 0).any(1)).any():
        raise ArtifactError(f"{where} mixes counts and −1 within a round")
    out = np.empty((n, len(REASONS)), np.int64)
    out[:, [REASONS.index(c) for c in columns]] = raw
    return out


def read(path: str | Path, *, check_fresh: bool = True) -> tuple[PlanResult, Provenance]:
    """The plan result and provenance stored in ``path`` (kind/version/freshness checked)."""
    with open_artifact(path, KIND, READ_VERSIONS, check_fresh=check_fresh) as (f, prov):
        require_attrs(f, path, ("levels", "units", "method"))
        for group in ("runs", "rounds", "trace"):
            if group not in f:
                raise ArtifactError(f"{path}: group /{group} is missing")
        g, h, t = f["runs"], f["rounds"], f["trace"]
        rounds_ptr = read_array(g, "rounds_indptr", np.int64)
        trace_ptr = read_array(g, "trace_indptr", np.int64)
        rd = {name: read_array(h, name) for name in
              ("units", "contacts", "contact_normals", "sample", "palm2obj", "joints",
               *_ROUND_FLOATS, *_ROUND_FIT, "on_tip")}
        rd_reason = read_strings(h, "reason")
        n_rd = len(rd["units"])
        if int(f.attrs["schema_version"]) >= 3:
            rd["observed_gap"] = read_array(h, "observed_gap")
            rd["contact_observed"] = read_array(h, "contact_observed", bool)
            require(rd["observed_gap"], f"{path}: /rounds/observed_gap", (n_rd, 3))
            require(rd["contact_observed"], f"{path}: /rounds/contact_observed", (n_rd, 3))
        else:
            rd["observed_gap"] = np.full((n_rd, 3), np.nan)
            rd["contact_observed"] = np.zeros((n_rd, 3), bool)
        rd["checked"] = _read_checked(h, n_rd, int(f.attrs["schema_version"]), str(path))
        _check_rounds(rd, rd_reason, rounds_ptr, trace_ptr, int(f.attrs["units"]), str(path))
        tr = {name: read_array(t, name) for name in (*_TRACE, "level", "round", "contacts")}
        require(tr["contacts"], f"{path}: /trace/contacts", (None, 3, 3), finite=True)
        run_ids = read_array(g, "run", np.int64)
        success = read_array(g, "success", bool)
        reasons = read_strings(g, "reason")
        times = read_array(g, "time_s", np.float64)
        evals = read_array(g, "evaluations", np.int64)
        n_runs = len(run_ids)
        for name, arr in (("success", success), ("reason", reasons), ("time_s", times),
                          ("evaluations", evals), ("rounds_indptr", rounds_ptr[1:]),
                          ("trace_indptr", trace_ptr[1:])):
            if np.ndim(arr) != 1 or len(arr) != n_runs:
                raise ArtifactError(f"{path}: /runs/{name} does not hold one entry per run")
        for name in tr:
            if len(tr[name]) != trace_ptr[-1]:
                raise ArtifactError(f"{path}: /trace/{name} has {len(tr[name])} rows, expected "
                                    f"{trace_ptr[-1]}")
        runs = []
        for i in range(len(run_ids)):
            hyps = tuple(
                Hypothesis(units=rd["units"][j], contacts=rd["contacts"][j],
                           contact_normals=rd["contact_normals"][j], theta=float(rd["theta"][j]),
                           q=float(rd["q"][j]), r=float(rd["r"][j]), sample=int(rd["sample"][j]),
                           palm2obj=rd["palm2obj"][j], joints=rd["joints"][j],
                           penetration=float(rd["penetration"][j]), reason=rd_reason[j],
                           time_s=float(rd["time_s"][j]), q_fit=float(rd["q_fit"][j]),
                           on_tip=rd["on_tip"][j].astype(bool),
                           observed_gap=rd["observed_gap"][j],
                           contact_observed=rd["contact_observed"][j].astype(bool),
                           checked=rd["checked"][j],
                           **{name: rd[name][j] for name in _ROUND_FIT})
                for j in range(rounds_ptr[i], rounds_ptr[i + 1]))
            s = slice(trace_ptr[i], trace_ptr[i + 1])
            runs.append(RunResult(
                run=int(run_ids[i]), success=bool(success[i]), reason=reasons[i], rounds=hyps,
                trace_theta=tr["theta"][s], trace_q=tr["q"][s], trace_r=tr["r"][s],
                trace_level=tr["level"][s], trace_round=tr["round"][s],
                trace_contacts=tr["contacts"][s].astype(np.float64),
                evaluations=int(evals[i]), time_s=float(times[i])))
        result = PlanResult(method=attr_str(f.attrs, "method"), levels=int(f.attrs["levels"]),
                            units=int(f.attrs["units"]), runs=tuple(runs),
                            searched=attr_str(f.attrs, "searched", "units"))
    return result, prov


def summary(path: str | Path) -> dict:
    """Headline figures for ``fgs inspect``."""
    with h5py.File(path, "r") as f:
        success = f["runs/success"][()]
        ptr = f["runs/rounds_indptr"][()]
        n_rounds = np.diff(ptr)
        times = f["runs/time_s"][()]
        reasons = [v.decode() if isinstance(v, bytes) else str(v) for v in f["rounds/reason"][()]]
        q = f["rounds/q"][()]
        chosen = ptr[1:][success] - 1
        out = {
            "runs": int(len(success)),
            "success_rate": float(success.mean()) if len(success) else 0.0,
            "rounds_mean": float(n_rounds[success].mean()) if success.any() else float("nan"),
            "time_per_round_s": float(times.sum() / n_rounds.sum()) if n_rounds.sum() else
            float("nan"),
            "method": attr_str(f.attrs, "method"),
            "levels": int(f.attrs["levels"]),
            "units": int(f.attrs["units"]),
            "searched": attr_str(f.attrs, "searched", "units"),
            "rounds_total": int(n_rounds.sum()),
            "q_mean_chosen": float(q[chosen].mean()) if len(chosen) else float("nan"),
            "round_failures": {name: reasons.count(name) for name in
                               ("no_force_closure", "residual", "fit", "collision", "touch",
                                "unseen")},
        }
        if "checked" in f["rounds"]:  # schema 4: every hypothesis the checks judged
            ds = f["rounds/checked"]
            # rounds that recorded their verdicts (a hand-built result may hold −1 rows)
            out["hypotheses_checked"] = verdict_totals(ds[()], _columns(ds))
    return out


__all__ = ["KIND", "SCHEMA_VERSION", "write", "read", "summary"]
