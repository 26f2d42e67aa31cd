"""Final checks of a round's hypothesis (docs/plan.md, "final checks"), batched over the runs.

``plan.final_check: fit`` (the default) judges the hand the kinematic fit
(:func:`fgs.hand.fit.fit_hand`) puts on the contacts — realization step 1 done exactly:

- (a) ``no_force_closure``: Q > 0 of the search's contacts, then Q > 0 and Q ≥ ``q_min`` of
  the points where the fitted fingers touch (with the object's normals there), and Q > 0 there
  with the friction cones narrowed by ``normal_margin`` (every normal may be off by that much);
- (b) ``fit``: every finger's surface point within ``fit_position_max`` of its contact and its
  surface normal within ``fit_normal_max_deg`` of the inward object normal;
- (c) ``collision``: the fitted posture against the **whole** cloud (:class:`CloudClearance`):
  every checked link but the distal ones keeps ``link_clearance`` from every cloud point, and
  with ``clearance_surface`` from the surface between them, each point's tangent disc (the
  simulator counts a link within its contact distance as touching), and the distal links, which
  rest on the object, sink no deeper than ``pad_penetration`` anywhere;
- (d) ``touch`` (with the cloud's normals): every cloud point a distal link comes within
  ``touch_distance`` of faces like its contact, within ``touch_normal_max_deg`` of the contact's
  normal — else the simulator's contact lands on that other surface, not on the planned one.

``plan.final_check: code`` is the paper's check, kept for the ablation: the nearest reach sample
aligned rigidly onto the contacts (pad points → contacts, pad normals → inward normals), (b) R ≤
``residual_max``, (c) that posture's non-distal links clear of the cloud as above.

Which links (c) tests (``links``): ``all`` (the default), ``non_fingertip`` (not the distal
links), ``palm`` (the palm and knuckles only) or ``none``.

With an ``unseen`` model (:class:`fgs.plan.unseen.UnseenSpace`, a scan's views; None for a
complete cloud) check (c) also rejects, as ``unseen``, a posture that puts a point of one of the
``unseen_links`` (same names as ``links``; the distal links reach round the silhouette and are
never tested) in the space behind the observed surface (docs/fit.md).

Fit mode's own methods (the fit, its seeds, the seeds' tests in rank order) are
:class:`fgs.plan.fit_check.FitCheck`, which :class:`FinalCheck` extends.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from fgs.geometry.transforms import fit_rigid
from fgs.hand.fit import surface_of
from fgs.plan.collision import CloudClearance
from fgs.plan.fit_check import FitCheck
from fgs.quality.core import cone_wrenches, epsilon, narrowed_friction

REASONS = ("", "no_force_closure", "residual", "fit", "collision", "touch", "unseen")


@dataclass(frozen=True)
class Alignment:
    """The hand a final check posed for one hypothesis (object frame, m, rad).

    palm2obj (4,4); joints (8,); penetration: m ≥ 0, the worst violation of check (c);
    link: that link's index when (c) failed, else −1; position_error (3,) m, normal_error (3,)
    rad per finger; local_points / local_normals (3,3): where each finger touches, in its distal
    link's frame (the point the simulator should bring onto the contact); on_tip (3,) bool:
    that point is on the tip round; q_fit: Q at the fitted fingers' contacts;
    observed_gap (3,) m: how far each finger's touching point is from the nearest cloud point
    (the observed surface).
    """

    palm2obj: np.ndarray
    joints: np.ndarray
    penetration: float
    link: int
    position_error: np.ndarray
    normal_error: np.ndarray
    local_points: np.ndarray
    local_normals: np.ndarray
    on_tip: np.ndarray
    q_fit: float
    observed_gap: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))


def normal_turn(positions: np.ndarray, normals: np.ndarray, tree, cloud_normals: np.ndarray,
                radius: float) -> np.ndarray:
    """``(u,)`` rad: for each unit (``positions, normals (u, 3)``, m, outward, object frame) the
    largest angle between its normal and the normals ``cloud_normals (n, 3)`` of the cloud
    points within ``radius`` (m) of it (``tree``: a cKDTree of those points), leaving out those
    facing away (dot ≤ 0: a thin part's far side); 0 without any. How far a contact's normal can
    turn when the finger lands up to ``radius`` from it."""
    pos = np.asarray(positions, float).reshape(-1, 3)
    nrm = np.asarray(normals, float).reshape(-1, 3)
    if tree is None or not len(pos):
        return np.zeros(len(pos))
    near = tree.query_ball_point(pos, float(radius))
    owner = np.repeat(np.arange(len(pos)), [len(i) for i in near])
    idx = np.fromiter((j for i in near for j in i), np.int64, len(owner))
    c = np.einsum("ij,ij->i", np.asarray(cloud_normals, float)[idx], nrm[owner])
    front = c > 0
    least = np.ones(len(pos))  # cos 0: no front-facing neighbour
    np.minimum.at(least, owner[front], c[front])
    return np.arccos(np.minimum(least, 1.0))


def cloud_noise(points: np.ndarray, k: int = 24, samples: int = 1000) -> float:
    """m: the cloud's noise, the median over up to ``samples`` points (a regular stride) of the
    RMS residual of their ``k`` nearest neighbours about a least-squares quadric (in the
    neighbourhood's principal frame). The quadric absorbs the surface's curvature, so a cloud
    sampled from a mesh gives about 0 and a depth scan its noise along the rays."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2 * k:
        return 0.0
    probe = pts[:: max(1, len(pts) // samples)]
    _, idx = cKDTree(pts).query(probe, k=k)
    nb = pts[idx] - pts[idx].mean(1, keepdims=True)  # (m, k, 3)
    _, _, vt = np.linalg.svd(nb, full_matrices=False)
    local = np.einsum("mkj,mij->mki", nb, vt)  # x, y in the tangent plane, z along the normal
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    design = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], -1)  # (m, k, 6)
    ata = np.einsum("mki,mkj->mij", design, design) + 1e-12 * np.eye(6)
    coef = np.linalg.solve(ata, np.einsum("mki,mk->mi", design, z)[..., None])[..., 0]
    resid = z - np.einsum("mki,mi->mk", design, coef)
    return float(np.median(np.sqrt((resid ** 2).sum(1) / (k - 6))))


class FinalCheck(FitCheck):
    """Checks (a)–(c) against one reachability set, hand and cloud.

    reach_set : :class:`fgs.reach.core.ReachSet`; ``index``: a :class:`fgs.reach.query.ReachIndex`
    over it (built when None) for the fit's seeds
    hand      : :class:`fgs.hand.HandModel`
    cloud     : (n, 3) float64, m, object frame (its centroid and radius are Q's c and λ)
    mode      : ``fit`` or ``code`` (module docstring); ``links``: the links (c) tests
    the remaining keywords: the ``plan`` config fields of the same names (docs/plan.md); the
    collision and touch tolerances widen by twice the cloud's noise (:func:`cloud_noise`)
    q_min     : the margin of checks (a) and (d) at the fitted posture (0: Q > 0 alone)
    normal_margin : rad, fit mode's check (a) also with every cone narrowed by this (0: off)
    one_sided : the cloud is one view's, its normals facing the camera: the touch check counts
    points that face away from a finger (None: when ``unseen`` holds one view)
    """

    def __init__(self, reach_set, hand, cloud: np.ndarray, *, mode: str = "fit",
                 residual_max: float = 0.15, link_clearance: float = 0.001,
                 pad_penetration: float = 0.0005, links: str = "all", fit_seeds: int = 16,
                 fit_iterations: int = 40, fit_keep: int = 3, fit_pool: int = 4,
                 fit_hold: str = "none", fit_min_gain: float = 1e-6,
                 fit_damping: str = "marquardt", fit_engine: str = "compiled",
                 fit_normal_weight: float = 0.001 / np.radians(10),
                 fit_standoff: float = 0.0005, fit_across_max: float = 0.00575,
                 fit_position_max: float = 0.002, fit_normal_max: float = np.radians(20.0),
                 touch_normal_max: float = np.radians(60.0), touch_distance: float = 0.001,
                 touch_quality: bool = True, q_min: float = 0.0,
                 normal_margin: float = 0.0,
                 friction: float = 0.5,
                 cone_edges: int = 8, index=None, normals: np.ndarray | None = None,
                 unseen=None, unseen_links: str = "non_fingertip",
                 one_sided: bool | None = None, clearance_surface: bool = True) -> None:
        if mode not in ("fit", "code"):
            raise ValueError(f"unknown final check {mode!r} (fit, code)")
        self.reach_set, self.hand, self.mode = reach_set, hand, mode
        pts = np.asarray(cloud, dtype=float).reshape(-1, 3)
        self.centroid = pts.mean(0) if len(pts) else np.zeros(3)
        self.radius = float(np.linalg.norm(pts - self.centroid, axis=1).max()) if len(pts) else 1.0
        self.residual_max = float(residual_max)
        # A cloud resolves its surface only to its noise: a point may lie ~2 sigma nearer the
        # hand than the surface it samples, so the collision and touch tests allow for that.
        self.noise = cloud_noise(pts)
        slack = 2.0 * self.noise
        self.link_clearance = float(link_clearance) - slack
        self.pad_penetration = float(pad_penetration) + slack
        self.fit_kw = dict(normal_weight=fit_normal_weight, standoff=fit_standoff,
                           across_max=fit_across_max, iterations=fit_iterations, keep=fit_keep,
                           hold=str(fit_hold), min_gain=float(fit_min_gain),
                           damping=str(fit_damping), engine=str(fit_engine))
        self.fit_seeds, self.fit_pool = int(fit_seeds), int(fit_pool)
        if mode == "fit" and self.fit_kw["engine"] == "compiled":
            from fgs.hand.fit_kernel import warm

            warm()  # the one-time compile (or cache load) outside any run's time
        self.position_max, self.normal_max = float(fit_position_max), float(fit_normal_max)
        self.mu, self.k = float(friction), int(cone_edges)
        pads = set(hand.pad_links)
        flexed = {hand.joints[j].child for f in hand.fingers for j in (f.proximal, f.distal)}
        skip = {"all": set(), "non_fingertip": pads, "palm": flexed | pads,
                "none": set(range(hand.n_links))}
        if links not in skip:
            raise ValueError(f"unknown collision link set {links!r} ({', '.join(skip)})")
        if unseen_links not in skip:
            raise ValueError(f"unknown unseen-space link set {unseen_links!r} ({', '.join(skip)})")
        self.unseen = unseen
        # one view's normals face its camera: a point facing away from a finger is not the far
        # side of a thin part there (CloudClearance.touch_angle)
        self.one_sided = (unseen is not None and unseen.n_views == 1) if one_sided is None \
            else bool(one_sided)
        if unseen is not None:
            from fgs.plan.unseen import link_points

            self._unseen_links = [i for i in range(hand.n_links)
                                  if i not in skip[unseen_links] | pads]
            on_link, owner = link_points(hand, self._unseen_links, spacing=0.006)
            self._unseen_pts = [on_link[owner == li] for li in self._unseen_links]
        if mode == "code":
            skip["all"] = pads  # a rigidly aligned sample does not rest its pads on the object
        self.checked = np.array([i for i in range(hand.n_links) if i not in skip[links]], np.int64)
        self.pad_mask = np.isin(self.checked, list(pads))
        # how deep a cloud point must be inside a checked link to violate (c) for certain: for
        # a link other than the pads, any depth while its clearance is positive, and past the
        # clearance once the noise allowance makes it negative (as in _exact_violation)
        self.deep_depth = np.where(self.pad_mask, self.pad_penetration,
                                   max(-self.link_clearance, 0.0))
        reach = max(self.link_clearance, 0.0) + 1e-3
        # Non-distal links keep their clearance from the surface between the points too
        # (CloudClearance ``patch``: each point's tangent disc, of the cloud's spacing); the
        # pads are left to the points, as a disc would reach past an edge they overhang.
        self.clearance = CloudClearance(hand, pts, reach=reach, normals=normals,
                                        patch="spacing" if clearance_surface else 0.0)
        self._surface_links = self.checked[~self.pad_mask]
        self.touch_normal_max = float(touch_normal_max)
        self.touch_distance = float(touch_distance) + slack
        self.touch_quality = bool(touch_quality)
        self.q_min = float(q_min)
        self.normal_margin = float(normal_margin)
        self.mu_margin = narrowed_friction(self.mu, self.normal_margin)
        if index is None and mode == "fit":
            from fgs.reach.query import ReachIndex

            index = ReachIndex(reach_set)
        self.index = index
        self._memo: dict[bytes, tuple[str, Alignment]] = {}
        self.memo_hits = 0
        self._seed_flags: dict[int, object] = {}  # seed_flag's, shared by with_margin's copies

    @classmethod
    def from_config(cls, reach_set, hand, cloud: np.ndarray, cfg, quality=None,
                    index=None, normals: np.ndarray | None = None,
                    unseen=None, one_sided: bool | None = None) -> FinalCheck:
        """The checks as ``cfg`` (:class:`fgs.plan.config.PlanConfig`) and ``quality``
        (:class:`fgs.quality.config.QualityConfig`, None: its defaults) set them; ``normals``
        (n, 3) outward, the cloud's, enable check (d); ``unseen`` (a scan's
        :class:`fgs.plan.unseen.UnseenSpace`) the unseen-space test when ``cfg.unseen_space``."""
        qkw = {} if quality is None else dict(friction=quality.friction,
                                              cone_edges=quality.cone_edges)
        if one_sided is None and unseen is not None:  # also with cfg.unseen_space off
            one_sided = unseen.n_views == 1
        return cls(reach_set, hand, cloud, mode=cfg.final_check, residual_max=cfg.residual_max,
                   link_clearance=cfg.link_clearance, pad_penetration=cfg.pad_penetration,
                   links=cfg.collision_links, fit_seeds=cfg.fit_seeds,
                   fit_iterations=cfg.fit_iterations, fit_keep=cfg.fit_keep,
                   fit_pool=cfg.fit_pool, fit_hold=cfg.fit_hold, fit_min_gain=cfg.fit_min_gain,
                   fit_damping=cfg.fit_damping, fit_engine=cfg.fit_engine,
                   fit_normal_weight=cfg.fit_normal_weight,
                   fit_standoff=cfg.fit_standoff, fit_across_max=cfg.fit_across_max,
                   fit_position_max=cfg.fit_position_max,
                   fit_normal_max=np.radians(cfg.fit_normal_max_deg),
                   touch_normal_max=np.radians(cfg.touch_normal_max_deg),
                   touch_distance=cfg.touch_distance, touch_quality=cfg.touch_quality,
                   q_min=cfg.q_min, normal_margin=np.radians(cfg.normal_margin_deg),
                   index=index,
                   normals=normals, unseen=unseen if cfg.unseen_space else None,
                   unseen_links=cfg.unseen_links, one_sided=one_sided,
                   clearance_surface=cfg.clearance_surface, **qkw)

    def with_margin(self, margin: float) -> FinalCheck:
        """This check with ``normal_margin`` = ``margin`` (rad; itself when it has that one). A
        shallow copy with a memo of its own; the cloud's trees, the reach index and the hand are
        shared."""
        if float(margin) == self.normal_margin:
            return self
        other = copy.copy(self)
        other.normal_margin = float(margin)
        other.mu_margin = narrowed_friction(self.mu, other.normal_margin)
        other._memo, other.memo_hits = {}, 0
        return other

    def without_margin(self) -> FinalCheck:
        """This check with ``normal_margin`` 0: what a sparse space gets
        (:func:`fgs.plan.core.plan`)."""
        return self.with_margin(0.0)

    def seed_flag(self, seeds: int):
        """The :class:`fgs.plan.seed_flag.SeedFlag` of this check's fit (``seeds`` nearest
        samples, the links other than the pads at check (c)'s depths, the cloud's distance
        grid), built once and shared by every space planned with it; None in code mode or
        without such links."""
        links = self.checked[~self.pad_mask]
        if self.mode != "fit" or not len(links) or self.clearance.tree is None:
            return None
        key, flags = int(seeds), self._seed_flags
        if key not in flags:
            from fgs.plan.seed_flag import SeedFlag

            flags[key] = SeedFlag(self.reach_set, self.index, self.hand, links,
                                  self.deep_depth[~self.pad_mask],
                                  self.clearance.distance_grid(), key)
        return flags[key]

    # --- the pieces -------------------------------------------------------------------------
    def quality(self, points: np.ndarray, normals_out: np.ndarray,
                mu: float | None = None) -> np.ndarray:
        """(B,) ε of contact sets ``points, normals_out (B, 3, 3)`` with this object's c and λ
        (friction ``mu``, None: the configured one)."""
        b = len(points)
        w = cone_wrenches(np.reshape(points, (-1, 3)), -np.reshape(normals_out, (-1, 3)),
                          self.centroid, self.radius, self.mu if mu is None else mu, self.k)
        return epsilon(w.reshape(b, 3, self.k, 6))

    def _link2obj(self, palm2obj: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """``(B, n_links, 4, 4)`` link2obj of postures ``palm2obj (B,4,4)``, ``joints (B,8)``."""
        return palm2obj[:, None] @ self.hand.fk(joints).link_frames

    def _violation(self, link2obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(worst violation (B,) m, its link (B,) or −1)`` of check (c). Postures with a
        cloud point deep inside a checked link are found first by counting
        (:meth:`CloudClearance.deep`; their violation is recorded as NaN: not measured); the
        others get the exact clearance."""
        b = len(link2obj)
        if len(self.checked) == 0:
            return np.zeros(b), np.full(b, -1)
        deep = self.clearance.deep(link2obj, self.checked, self.deep_depth)
        pen, link = np.full(b, np.nan), deep.copy()
        rest = np.flatnonzero(deep < 0)
        if rest.size:
            pen[rest], link[rest] = self._exact_violation(link2obj[rest])
        return pen, link

    def _exact_violation(self, link2obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = len(link2obj)
        clear = self.clearance(link2obj, self.checked, self._surface_links)[:, self.checked]
        limit = np.where(self.pad_mask, -self.pad_penetration, self.link_clearance)
        excess = limit - clear  # > 0: violated
        worst = excess.argmax(1)
        viol = excess[np.arange(b), worst]
        return np.maximum(-clear.min(1), 0.0), np.where(viol > 0, self.checked[worst], -1)

    def _unseen_hit(self, link2obj: np.ndarray) -> np.ndarray:
        """``(B,)`` the first tested link with a point in unseen space, else −1."""
        b = len(link2obj)
        out = np.full(b, -1, np.int64)
        if self.unseen is None:
            return out
        for li, pts in zip(self._unseen_links, self._unseen_pts, strict=True):
            todo = np.flatnonzero(out < 0)
            if not todo.size or not len(pts):
                continue
            f = link2obj[todo, li]
            world = np.einsum("bij,mj->bmi", f[:, :3, :3], pts) + f[:, None, :3, 3]
            out[todo[self.unseen.inside(world).any(1)]] = li
        return out

    def observed(self, points: np.ndarray) -> np.ndarray:
        """``(...,)`` m: the distance of ``points (..., 3)`` to the nearest cloud point (the
        observed surface; inf for an empty cloud)."""
        p = np.asarray(points, float)
        if self.clearance.tree is None:
            return np.full(p.shape[:-1], np.inf)
        d, _ = self.clearance.tree.query(p.reshape(-1, 3))
        return d.reshape(p.shape[:-1])

    # --- the check --------------------------------------------------------------------------
    def batch(self, contacts: np.ndarray, normals_out: np.ndarray, q: np.ndarray,
              r: np.ndarray, sample: np.ndarray) -> list[tuple[str, Alignment]]:
        """``[(reason, alignment)]`` for B hypotheses: ``contacts, normals_out (B,3,3)``, the
        search's Q and R ``(B,)`` and nearest sample ``(B,)`` (−1: none). reason '' = passed."""
        c = np.asarray(contacts, float).reshape(-1, 3, 3)
        m = np.asarray(normals_out, float).reshape(-1, 3, 3)
        q = np.atleast_1d(np.asarray(q, float))
        r = np.atleast_1d(np.asarray(r, float))
        sample = np.atleast_1d(np.asarray(sample, np.int64))
        if len(c) == 0:
            return []
        # The check is a function of its inputs, row by row (the fit's problems do not interact
        # in a batch), and a plan's runs and rounds check the same hypotheses again (up to half
        # of them on small spaces): each is checked once.
        keys = [c[i].tobytes() + m[i].tobytes() + q[i:i + 1].tobytes() + r[i:i + 1].tobytes()
                + sample[i:i + 1].tobytes() for i in range(len(c))]
        out = [self._memo.get(key) for key in keys]
        todo: dict[bytes, int] = {}
        for i, (key, hit) in enumerate(zip(keys, out, strict=True)):
            if hit is None:
                todo.setdefault(key, i)
        if todo:
            rows = np.fromiter(todo.values(), np.int64, len(todo))
            fresh = self._batch(c[rows], m[rows], q[rows], r[rows], sample[rows])
            for _, al in fresh:  # shared by every hypothesis that repeats it: read-only
                for value in vars(al).values():
                    if isinstance(value, np.ndarray):
                        value.setflags(write=False)
            if len(self._memo) + len(rows) > self.MEMO_MAX:
                self._memo.clear()
            self._memo.update(zip(todo, fresh, strict=True))
            out = [self._memo[key] if hit is None else hit
                   for key, hit in zip(keys, out, strict=True)]
        self.memo_hits += len(keys) - len(todo)
        return out

    #: remembered checks before the memo starts again (about 2 KB each: ~40 MB at most; a
    #: plan of 100 runs checks a few thousand distinct hypotheses)
    MEMO_MAX = 20_000

    def _batch(self, c: np.ndarray, m: np.ndarray, q: np.ndarray, r: np.ndarray,
               sample: np.ndarray) -> list[tuple[str, Alignment]]:
        """:meth:`batch` without the memo, on distinct rows."""
        b = len(c)
        rs = self.reach_set
        if self.mode == "fit":
            return self._batch_fit(c, m, q)
        # code mode: the nearest sample, rigidly aligned
        s = np.clip(sample, 0, rs.n_samples - 1)
        palm = fit_rigid(rs.pad_centres[s], c, rs.pad_normals[s], -m)
        joints = rs.joints[s]
        placed = np.einsum("bij,bfj->bfi", palm[:, :3, :3], rs.pad_centres[s]) \
            + palm[:, None, :3, 3]
        pos = np.linalg.norm(placed - c, axis=-1)
        turned = np.einsum("bij,bfj->bfi", palm[:, :3, :3], rs.pad_normals[s])
        nrm = np.arccos(np.clip(-np.einsum("bfi,bfi->bf", turned, m), -1, 1))
        if rs.local_points is not None and rs.local_normals is not None:
            lp, ln = rs.local_points[s], rs.local_normals[s]
        else:  # pad-centre samples: the pad centre and face normal of every finger
            pad = self.hand.pad
            r_face = pad.face2link[:3, :3]
            lp = np.broadcast_to(r_face @ [pad.centre_u, pad.offset, 0.0], (b, 3, 3)).copy()
            ln = np.broadcast_to(r_face[:, 1], (b, 3, 3)).copy()
        tip = np.zeros((b, 3), bool) if rs.local_points is None else \
            surface_of(self.hand, rs.local_points[s]) > self.hand.pad.length
        q_fit = q.astype(float)
        reach_ok = (r <= self.residual_max) & (sample >= 0)
        reason = np.full(b, "", dtype=object)
        reason[~(q > 0)] = "no_force_closure"
        reason[(reason == "") & ~reach_ok] = "residual"
        pen, link = np.zeros(b), np.full(b, -1)
        todo = np.flatnonzero(reason == "")
        if todo.size:
            pen[todo], link[todo] = self._posture_violation(palm[todo], joints[todo])
            reason[todo[link[todo] >= 0]] = "collision"
        todo = np.flatnonzero(reason == "")
        if todo.size and self.unseen is not None:
            hit = self._unseen_hit(self._link2obj(palm[todo], joints[todo]))
            reason[todo[hit >= 0]] = "unseen"
            link[todo[hit >= 0]] = hit[hit >= 0]
        return self._records(reason, palm, joints, pen, link, pos, nrm, lp, ln, tip, q_fit,
                             self.observed(placed))

    def _posture_violation(self, palm2obj: np.ndarray, joints: np.ndarray):
        return self._violation(self._link2obj(palm2obj, joints))

    @staticmethod
    def _records(reason, palm, joints, pen, link, pos, nrm, lp, ln, tip, q_fit, gap):
        return [(str(reason[i]), Alignment(palm[i], joints[i], float(pen[i]), int(link[i]),
                                           pos[i], nrm[i], lp[i], ln[i], tip[i], float(q_fit[i]),
                                           gap[i]))
                for i in range(len(reason))]

    def __call__(self, contacts: np.ndarray, normals_out: np.ndarray, q: float, r: float,
                 sample: int) -> tuple[str, Alignment]:
        """``(reason, alignment)`` of one hypothesis (:meth:`batch` of one)."""
        return self.batch(np.asarray(contacts)[None], np.asarray(normals_out)[None],
                          np.array([q]), np.array([r]), np.array([sample]))[0]


__all__ = ["FinalCheck", "Alignment", "REASONS", "cloud_noise", "normal_turn"]
