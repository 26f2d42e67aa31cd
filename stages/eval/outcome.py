"""What the experiments need from the pipeline, as small records independent of the stages' own.

:class:`Space` is one object's fingertip space as the planner sees it (from the mesh, a noisy
multi-view scan or a single view); :class:`RunOutcome` is one planning run and the realization
of its final hypothesis. :mod:`fgs.eval.pipeline` fills them by calling the stage cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SOURCES = ("mesh", "noisy", "partial")


@dataclass(frozen=True)
class Space:
    """name, size (r1/r2), radius m, source (mesh/noisy/partial);
    vertices (v,3) m / faces (f,3): the true mesh; points/normals (n,3): the cloud planned on
    (outward normals); units : |Ω|; centroid (3,) m; object_radius m;
    observed (k,3) m: noise-free scanned surface points (partial/noisy only, else empty);
    handles : stage records the pipeline needs again (fingertip space, hierarchy, ...)."""

    name: str
    size: str
    radius: float
    source: str
    vertices: np.ndarray
    faces: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    units: int
    centroid: np.ndarray
    object_radius: float
    observed: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    handles: dict[str, Any] = field(default_factory=dict)

    @property
    def searched_units(self) -> int:
        """The units the planner searched: with the reserve when it took it
        (:mod:`fgs.plan.reserve`), else ``units`` (also before any plan)."""
        search = self.handles.get("search")
        return search.levels[0].size if search is not None else self.units


@dataclass(frozen=True)
class RunOutcome:
    """One run of the planner (until a hypothesis passes or max_rounds) and its realization.

    planned : a hypothesis passed the final check; rounds : rounds used (all when none passed);
    plan_time_s : planning time of those rounds; contacts (3,3) m / contact_normals (3,3) outward
    of the final hypothesis (NaN when none); q_plan, r_plan, theta_plan of it;
    realized : the realization was attempted; stable : the executed grasp is stable;
    stable_point, stable_line : it is so with one point per pad (realize.contact_extent point),
    and with each pad's contact segment (line); each the same as ``stable`` when the
    realization did not record that Q;
    q_real : Q of the realized contacts; realized_contacts (3,3) m (NaN when a pad is off);
    realize_time_s; reason : '' or why the run did not end stable;
    trace : per-iteration arrays of the final round (theta, q, r, level);
    error_trace : contact error per descent iteration, m;
    round_reasons : the final-check outcome of every round ('' = passed);
    fit_position_error (3,) m, fit_normal_error (3,) rad, on_tip (3,) bool: how the final
    check posed the fingers on the final hypothesis (NaN / False when none);
    palm2obj (4,4) / joints (8,) rad : the realized grasp (NaN when not realized).
    """

    planned: bool
    rounds: int
    plan_time_s: float
    contacts: np.ndarray
    contact_normals: np.ndarray
    q_plan: float = float("nan")
    r_plan: float = float("nan")
    theta_plan: float = float("nan")
    realized: bool = False
    stable: bool = False
    stable_point: bool = False
    stable_line: bool = False
    q_real: float = float("nan")
    realized_contacts: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    realize_time_s: float = 0.0
    reason: str = ""
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    error_trace: np.ndarray = field(default_factory=lambda: np.zeros(0))
    round_reasons: tuple[str, ...] = ()
    fit_position_error: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    fit_normal_error: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    on_tip: np.ndarray = field(default_factory=lambda: np.zeros(3, bool))
    palm2obj: np.ndarray = field(default_factory=lambda: np.full((4, 4), np.nan))
    joints: np.ndarray = field(default_factory=lambda: np.full(8, np.nan))

    @property
    def time_per_round_s(self) -> float:
        return self.plan_time_s / max(self.rounds, 1)
