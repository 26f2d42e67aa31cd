"""Realizing a grasp hypothesis with the hand against the true object mesh (CONVENTIONS.md §7, paper §IV-D).

Steps, each recorded in the :class:`Realization`:

1. **align**: pose the hand with the plan's aligned palm pose ``palm2obj`` and initial joints
   (with ``align_backoff`` > 0, a palm or knuckle inside the object withdraws the palm along its
   approach axis in 2 mm steps, up to that distance, before the round is given up);
2. **open** every finger with a penetrating link, in ``open_steps`` proportional steps towards
   the open configuration, until it is free (``open_mode``: ``joint``, the default, scales both
   flexion joints towards 0; ``drive`` runs the finger's motor back — the distal follows at
   the coupling ratio, keeping a breakaway offset, so closing retraces the planned posture);
   when the hand so realized is not stable and a finger opened only for a pad no deeper than
   ``keep_depth`` (the plan's own allowance), the hypothesis is realized again with such pads
   kept where the plan put them, and that is taken if it is stable;
3. **close** all fingers with the Barrett coupling (distal += step/3 per proximal step); when a
   finger's non-pad link touches, its proximal locks (TorqueSwitch breakaway) and the distal keeps
   closing; a finger stops when its pad touches (a bisection makes the touch exact to
   ``contact_distance``);
4. **descent**: numerical gradient descent on the palm pose (6 DoF) and joints that brings the
   simulated contacts onto the synthesized ones without penetration (:mod:`fgs.realize.descent`).

The hand is posed kinematically in a *world* (duck-typed: ``set_state(palm2obj, joints)``,
``distances(threshold, links=None) -> LinkDistances``, ``link_index(name)``, ``link_names``),
normally :class:`fgs.realize.sim.Simulator`; this module itself never imports pybullet.
Frames: everything in the object frame; units m, rad.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from fgs.realize.config import RealizeConfig
from fgs.realize.contacts import evaluate_state
from fgs.realize.descent import descend
from fgs.realize.extent import extent_contacts, line_ends
from fgs.realize.fingers import CLOSE_FAILS, COLLIDE_EPS, OPEN_FAILS, close_fingers, open_fingers
from fgs.realize.handspec import HandSpec

log = logging.getLogger(__name__)

#: Why a round does not realize: every reason is "<one of these>: <details>".
REASONS = (
    "aligned palm intersects the object",  # step 1: palm / knuckles inside the object
    OPEN_FAILS,  # step 2: a finger collides even fully open
    CLOSE_FAILS,  # step 3: a finger closes to its limits untouched
    "pad off the object after descent",  # step 4 result: a pad no longer touches
    "links other than the pads touch",  # step 4 result
    "penetration too deep",  # step 4 result: deeper than cfg.max_penetration
)
#: palm withdrawal step of ``align_backoff`` (m)
BACKOFF_STEP = 0.002
#: quality(positions (3,3), outward normals (3,3)) -> Q
QualityFn = Callable[[np.ndarray, np.ndarray], float]
#: surface_normals(points (n,3)) -> outward unit normals (n,3) of the object there
NormalFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Hypothesis:
    """One planned round: contacts (3,3) m and outward normals (3,3), object frame; palm2obj
    (4,4); joints (8,) rad; ``round`` index in its run; ``plan_time_s`` its planning time;
    ``local_points`` / ``local_normals`` (3,3): the reach sample's finger contact points (m) and
    their outward finger normals, each in its distal (pad) link's frame — the points the
    descent brings onto ``contacts``; None: the pad centres (``contact_region: pad_centre``)."""

    contacts: np.ndarray
    contact_normals: np.ndarray
    palm2obj: np.ndarray
    joints: np.ndarray
    round: int = 0
    plan_time_s: float = 0.0
    local_points: np.ndarray | None = None
    local_normals: np.ndarray | None = None


@dataclass(frozen=True)
class Realization:
    """The outcome of realizing one hypothesis.

    ok : the hand realizes it collision-free apart from the pads, all pads touching
    reason : '' when ok, else why not (one line)
    palm2obj (4,4), joints (8,) : the final state
    contacts (3,3) m, normals (3,3) outward : realized contacts on the object (NaN if a pad is off)
    touching : names of links within ``contact_distance`` of the object
    max_penetration : m (>= 0)
    q : quality of the realized contacts (0 unless every pad touches): ``q_point``, or
        ``q_line`` with ``contact_extent`` line (:mod:`fgs.realize.extent`)
    stable : q > 0 and only the pads touch and max_penetration <= cfg.max_penetration
    opened : (3,) fraction each finger was opened in step 2 (0 = not opened)
    locked : (3,) bool, proximal locked by the TorqueSwitch in step 3
    error_trace : (iters+1,) mean contact error per descent iteration, m (Fig. 13 right)
    stage_joints : (4, 8) joints after align, open, close, descent; stage_palm (4,4,4)
    time_s : wall time of this realization
    round : the hypothesis' round in its run; targets (3,3) m, target_normals (3,3) outward:
    the synthesized contacts
    """

    ok: bool
    reason: str
    palm2obj: np.ndarray
    joints: np.ndarray
    contacts: np.ndarray
    normals: np.ndarray
    touching: tuple[str, ...]
    max_penetration: float
    q: float
    stable: bool
    opened: np.ndarray
    locked: np.ndarray
    error_trace: np.ndarray
    stage_joints: np.ndarray
    stage_palm: np.ndarray
    time_s: float
    round: int = 0
    targets: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    target_normals: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    #: (3,3) m, distal-link frames: the finger points the descent brought onto the targets
    #: (None: the pad-centre model)
    local_points: np.ndarray | None = None
    #: Q with one point per pad (the simulator's closest point) and with each pad's contact
    #: segment (:mod:`fgs.realize.extent`), whichever ``q`` is (NaN: not recorded). The line
    #: model's contacts include the point model's, so its Q is at least the point model's; with
    #: ``contact_extent`` point it is computed only where the point model's Q is 0 (NaN where
    #: that one is positive: the line model is then stable too, :meth:`stable_with`)
    q_point: float = float("nan")
    q_line: float = float("nan")
    #: (3, 2, 3) m: the ends of each pad's contact segment (NaN: not computed, or the pad does
    #: not touch)
    contact_ends: np.ndarray = field(default_factory=lambda: np.full((3, 2, 3), np.nan))

    def stable_with(self, model: str) -> bool | None:
        """Whether the grasp is stable with Q of the contact model ``model`` (``point``:
        ``q_point``, ``line``: ``q_line``), as ``stable`` is with ``q``. The line model with
        ``q_line`` not computed (NaN) and ``q_point`` > 0 is stable when the grasp is ``ok``
        (its contacts include the point model's); otherwise None where that Q was not
        recorded."""
        q = {"point": self.q_point, "line": self.q_line}[model]
        if model == "line" and np.isnan(q) and self.q_point > 0:
            return bool(self.ok)  # the line model's contacts include the point model's
        return None if np.isnan(q) else bool(self.ok and q > 0)


@dataclass(frozen=True)
class RunResult:
    """A run: its rounds walked in order until one realized.

    chosen : index into ``attempts`` of the realized round, -1 if none
    rounds : plan rounds consumed (up to and including the chosen one; all if none)
    time_s : planning time of those rounds + realization time of the attempts
    """

    attempts: tuple[Realization, ...]
    attempted_rounds: tuple[int, ...]
    chosen: int
    rounds: int
    time_s: float

    @property
    def final(self) -> Realization | None:
        return self.attempts[self.chosen] if self.chosen >= 0 else None

    @property
    def stable(self) -> bool:
        return self.final is not None and self.final.stable


def _finger_rows(world, spec: HandSpec) -> list[list[int]]:
    return [[world.link_index(n) for n in f.links] for f in spec.fingers]


def _palm_rows(world, spec: HandSpec) -> list[int]:
    finger = {n for f in spec.fingers for n in f.links}
    return [i for i, n in enumerate(world.link_names) if n not in finger]


#: the simulator's closest-point normal is a few degrees off a flush face contact (2.3° measured
#: on the synthetic box at zero distance); a mesh normal farther than this from it belongs to
#: another face than the one the pad pushes on
CREASE_DEG = 10.0


def crease_normals(mesh_normals: np.ndarray, sim_normals: np.ndarray) -> np.ndarray:
    """``(n, 3)`` the contact normals Q is computed with: each contact's closest-triangle
    normal, except where the simulator's direction of closest approach (finite rows of
    ``sim_normals``) is more than :data:`CREASE_DEG` from it — a contact on a crease or a
    corner of the mesh, whose closest triangle may be either face's, or on a triangle wound
    the wrong way — where the contact pushes along the simulator's direction."""
    m = np.asarray(mesh_normals, float)
    s = np.asarray(sim_normals, float)
    ok = np.isfinite(s).all(1)
    cos = np.einsum("ij,ij->i", np.where(ok[:, None], s, 0.0), np.nan_to_num(m))
    off = ok & (cos < np.cos(np.radians(CREASE_DEG)))
    return np.where(off[:, None], s, m)


def realize_hypothesis(
    world,
    spec: HandSpec,
    hyp: Hypothesis,
    cfg: RealizeConfig,
    quality: QualityFn,
    surface_normals: NormalFn,
) -> Realization:
    """Steps 1-4 for one hypothesis; a failure is a result with its ``reason``, never a crash."""
    t0 = time.perf_counter()
    rows = _finger_rows(world, spec)
    palm_rows = _palm_rows(world, spec)
    palm = np.asarray(hyp.palm2obj, dtype=float)
    q_align = spec.clip(hyp.joints)
    stage_j = [q_align]
    stage_p = [palm]

    def result(reason, palm2obj, q, trace=(), opened=None, locked=None):
        ev = evaluate_state(world, spec, palm2obj, q, cfg)
        fill = 4 - len(stage_j)
        sj = np.array(stage_j + [q] * fill)
        sp = np.array(stage_p + [palm2obj] * fill)
        contacts = ev.contacts
        normals = np.full((3, 3), np.nan)
        pads_on = np.isfinite(contacts).all()
        if pads_on:
            normals = surface_normals(contacts)
            if cfg.contact_normal == "simulator":
                normals = crease_normals(normals, ev.normals)
        q_point = float(quality(contacts, normals)) if pads_on else 0.0
        # Q of the line model too where it may decide something (the record compares the two):
        # it decides with contact_extent line, and it can differ in its verdict only where the
        # point model's Q is 0, its contacts including the point model's. Elsewhere it is not
        # computed: qhull on its up to 72 wrenches took a quarter of realize's time.
        ends, q_line = np.full((3, 2, 3), np.nan), float("nan")
        if pads_on and spec.pad_across is not None:
            pad_rows = [world.link_index(n) for n in spec.pad_links]
            ends = line_ends(world, pad_rows, spec.pad_across, spec.pad_width, contacts,
                             cfg.extent_tolerance, getattr(surface_normals, "closest", None),
                             spec.pad_origin)
            if cfg.contact_extent == "line" or not q_point > 0:
                # max: the segments' contacts include the points', and qhull may still give up
                q_line = max(q_point, float(quality(*extent_contacts(contacts, ends, normals))))
        elif not pads_on:
            q_line = 0.0
        q_val = q_line if cfg.contact_extent == "line" and np.isfinite(q_line) else q_point
        pad_set = set(spec.pad_links)
        only_pads = set(ev.touching) <= pad_set
        ok = not reason
        if ok and not pads_on:
            off = [f.name for f, c in zip(spec.fingers, contacts, strict=True) if not np.isfinite(c).all()]
            ok, reason = False, f"{REASONS[3]}: {', '.join(off)}"
        if ok and not only_pads:
            bad = sorted(set(ev.touching) - pad_set)
            ok, reason = False, f"{REASONS[4]}: {', '.join(bad)}"
        if ok and ev.max_penetration > cfg.max_penetration:
            ok, reason = False, (f"{REASONS[5]}: {ev.max_penetration * 1e3:.2f} mm > "
                                 f"{cfg.max_penetration * 1e3:.2f} mm")
        stable = bool(ok and q_val > 0)
        n = len(spec.fingers)
        return Realization(
            ok=ok, reason=reason, palm2obj=palm2obj, joints=q, contacts=contacts,
            normals=normals, touching=ev.touching, max_penetration=ev.max_penetration,
            q=q_val, stable=stable, q_point=q_point, q_line=q_line, contact_ends=ends,
            opened=np.zeros(n) if opened is None else opened,
            locked=np.zeros(n, bool) if locked is None else locked,
            error_trace=np.asarray(trace, dtype=float), stage_joints=sj, stage_palm=sp,
            time_s=time.perf_counter() - t0, round=int(hyp.round),
            targets=np.asarray(hyp.contacts, dtype=float),
            target_normals=np.asarray(hyp.contact_normals, dtype=float),
            local_points=None if hyp.local_points is None else np.asarray(hyp.local_points, float),
        )

    # 1. align
    world.set_state(palm, q_align)
    d = world.distances(cfg.contact_distance).distance
    k = 0
    # Optional: withdraw the palm along its approach axis (-z) until palm and knuckles are free.
    while (d[palm_rows] < -COLLIDE_EPS).any() and (k + 1) * BACKOFF_STEP <= cfg.align_backoff + 1e-12:
        k += 1
        palm = palm.copy()
        palm[:3, 3] -= BACKOFF_STEP * palm[:3, 2]
        world.set_state(palm, q_align)
        d = world.distances(cfg.contact_distance).distance
    stage_p[0] = palm
    if (d[palm_rows] < -COLLIDE_EPS).any():
        bad = [world.link_names[r] for r in palm_rows if d[r] < -COLLIDE_EPS]
        return result(f"{REASONS[0]}: {', '.join(bad)}", palm, q_align)
    # 2. open
    q_open, opened, reason, shallow = open_fingers(world, spec, palm, q_align, rows, cfg)
    out = _close_and_descend(world, spec, hyp, cfg, palm, q_open, opened, reason, rows, stage_j,
                             stage_p, result)
    # (shallow is never set when keep_depth <= pad_open_depth: no pad lies in between)
    if out.stable or not shallow:
        return out
    # The re-closed fingers did not hold. The plan posed those pads within its allowance in
    # the object: realize the hand again with them kept where the plan put them, and take that
    # if it holds; both attempts' time counts.
    kept = realize_hypothesis(world, spec, hyp, replace(cfg, pad_open_depth=cfg.keep_depth),
                              quality, surface_normals)
    return replace(kept if kept.stable else out, time_s=time.perf_counter() - t0)


def _close_and_descend(world, spec, hyp, cfg, palm, q_open, opened, reason, rows, stage_j,
                       stage_p, result) -> Realization:
    """Steps 3 and 4 of :func:`realize_hypothesis` after step 2's ``(q_open, opened, reason)``;
    ``result`` makes the record (and the stage lists collect the postures)."""
    stage_j.append(q_open)
    stage_p.append(palm)
    if reason:
        return result(reason, palm, q_open, opened=opened)
    # 3. close
    q_close, locked, reason = close_fingers(world, spec, palm, q_open, rows, cfg)
    stage_j.append(q_close)
    stage_p.append(palm)
    if reason:
        return result(reason, palm, q_close, opened=opened, locked=locked)
    # 4. descent
    palm_d, q_d, trace = descend(world, spec, palm, q_close, np.asarray(hyp.contacts, float), cfg,
                                 hyp.local_points if cfg.contact_point == "sampled" else None,
                                 hyp.contact_normals)
    stage_j.append(q_d)
    stage_p.append(palm_d)
    final = result("", palm_d, q_d, trace, opened, locked)
    if cfg.keep_closed and not final.stable:
        stage_j[-1], stage_p[-1] = q_close, palm
        closed = result("", palm, q_close, trace[:1], opened, locked)
        if closed.stable:
            log.debug("descent lost the grasp (%s); the closed hand is kept", final.reason)
            return closed
    return final


def realize_run(
    world,
    spec: HandSpec,
    hypotheses: Iterable[Hypothesis],
    cfg: RealizeConfig,
    quality: QualityFn,
    surface_normals: NormalFn,
    rounds_total: int | None = None,
    plan_time_total: float = 0.0,
) -> RunResult:
    """Walk a run's hypotheses in order until one realizes (``ok``).

    ``hypotheses`` may be lazy (e.g. a planner producing new rounds on demand). The run's rounds
    count plan rounds up to the chosen one (``rounds_total`` and ``plan_time_total`` describe
    the whole run for when none realizes).
    """
    attempts: list[Realization] = []
    ids: list[int] = []
    chosen = -1
    plan_time = 0.0
    last_round = -1
    for hyp in hypotheses:
        res = realize_hypothesis(world, spec, hyp, cfg, quality, surface_normals)
        attempts.append(res)
        ids.append(int(hyp.round))
        last_round = int(hyp.round)
        plan_time = max(plan_time, float(hyp.plan_time_s))
        log.debug("round %d: %s", hyp.round, res.reason or "realized")
        if res.ok:
            chosen = len(attempts) - 1
            break
    realize_time = float(sum(a.time_s for a in attempts))
    if chosen >= 0:
        rounds = last_round + 1
    else:
        rounds = rounds_total if rounds_total is not None else last_round + 1
        plan_time = plan_time_total if rounds_total is not None else plan_time
    return RunResult(tuple(attempts), tuple(ids), chosen, max(rounds, 1), plan_time + realize_time)


def sample_contacts(reach, sample: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The finger contact points and normals ``(3,3)`` each (distal-link frames) of reach
    sample ``sample``; ``(None, None)`` when ``reach`` is None, stores no local points
    (``contact_region: pad_centre``) or the index is out of range (-1: no sample)."""
    lp = getattr(reach, "local_points", None)
    ln = getattr(reach, "local_normals", None)
    if lp is None or ln is None or not 0 <= int(sample) < len(lp):
        return None, None
    return np.asarray(lp[int(sample)], float), np.asarray(ln[int(sample)], float)


def hypotheses_of(plan_run, reach=None) -> tuple[list[Hypothesis], int, float]:
    """A planner run (``fgs.plan.core.RunResult``) as realization input.

    Returns ``(hypotheses, rounds_total, plan_time_total_s)``: the rounds that passed the plan's
    final checks, in order, each with its round index and the run's cumulative planning time
    up to it, and the run's whole round count and planning time (for a run none realizes).
    Each hypothesis carries where its fingers touch: the points the plan's final check posed
    on the contacts (the fit's, ``h.local_points``) when the plan recorded them, else the reach
    sample's (:func:`sample_contacts`, ``reach`` = the plan's :class:`fgs.reach.core.ReachSet`),
    else the pad centres.
    """
    hyps = []
    cum = 0.0
    for i, h in enumerate(plan_run.rounds):
        cum += float(h.time_s)
        if h.reason == "":
            lp, ln = getattr(h, "local_points", None), getattr(h, "local_normals", None)
            if lp is None or ln is None or not (np.isfinite(lp).all() and np.isfinite(ln).all()):
                lp, ln = sample_contacts(reach, h.sample)
            hyps.append(Hypothesis(
                contacts=np.asarray(h.contacts, float), contact_normals=np.asarray(h.contact_normals, float),
                palm2obj=np.asarray(h.palm2obj, float), joints=np.asarray(h.joints, float),
                round=i, plan_time_s=cum, local_points=lp, local_normals=ln))
    return hyps, len(plan_run.rounds), cum
