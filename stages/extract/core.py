"""Fingertip units from an oriented point cloud (docs/CONVENTIONS.md §2, paper §III-A, Eq. 2).

A candidate p_i (the cloud subsampled Poisson-disk at spacing s = r/2) becomes a fingertip unit
ω_i = (p_i, n̄_i) when the cloud around it supports a flat disc of radius r. Its neighbourhood
N_i is every cloud point within r of p_i whose normal faces the same way as the candidate's
(n_j·n_i > ``facing_min_cos``): points on the far side of a thin part or across a sharp edge
cannot touch the disc. With n̄_i the normalised mean normal of N_i (the unit's normal), the
criteria, checked in this order (the first that fails is the candidate's reason):

* ``sparse``     — |N_i| < ``min_points_per_disc``;
* ``planarity``  — std over N_i of the signed distances (p_j − p_i)·n̄_i exceeds
  ``planarity_max``·r;
* ``normal``     — RMS over N_i of the angle between n_j and n̄_i exceeds
  ``normal_spread_max_deg``;
* ``support``    — (switchable) the disc is not covered on all sides: the centroid of N_i
  projected on the disc plane lies farther than ``support_centroid_max``·r from p_i, or the
  points of the outer ring (ρ ∈ [``support_ring_inner``·r, r]) leave an angular gap wider than
  360°/``support_sectors``. The gap is measured between sorted azimuths, so it does not depend
  on the in-plane basis and the test is invariant under rigid motions. Two exceptions
  (:mod:`fgs.extract.support`): missing support on the side of a *scan border* (the surface
  goes on unseen) is not held against the disc; and a candidate on a part narrower than the
  disc is accepted by *strip support* when a strip of surface runs the disc's length under it.

The disc axis is n̄_i rather than the candidate's own normal n_i (docs/CONVENTIONS.md's wording): it is the
normal the unit carries, and it is not thrown off by one noisy normal.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from fgs.errors import InputError
from fgs.extract.config import ExtractConfig
from fgs.extract.support import (
    DISC,
    SCAN_BORDER,
    STRIP,
    SUPPORT_MODES,
    border_on_gap_side,
    max_gaps,
    strip_support,
)
from fgs.geometry.neighbours import radius_neighbourhoods, segment_sum
from fgs.geometry.sampling import poisson_disk_subsample
from fgs.quality.core import ENUMERATE_CONTACTS

log = logging.getLogger(__name__)

REASONS = ("accepted", "sparse", "planarity", "normal", "support")
ACCEPTED, SPARSE, PLANARITY, NORMAL, SUPPORT = range(len(REASONS))


@dataclass(frozen=True)
class FingertipSpace:
    """The fingertip units of one object for one fingertip size (object frame, m).

    points (n, 3), normals (n, 3) unit outward — the object's cloud; normals_source : str
    radius : disc radius r, m ; spacing : candidate spacing s, m
    candidates (m,) int64 — indices into points ; reason (m,) int8 — codes into REASONS
    unit_positions (u, 3) m — the candidate moved along n̄ onto the fitted quadric
    (:func:`surface_height`) ; unit_normals (u, 3) unit outward ; unit_candidate (u,) int64
    centroid (3,) m — cloud centroid c ; object_radius : L = max ‖p − c‖, m
    n_neighbours (m,) int64 — |N_i| ; planarity (m,) — std of signed distances / r ;
    normal_spread_deg (m,) — RMS angle to n̄_i ; centroid_offset (m,) — / r ;
    max_gap_deg (m,) — largest azimuthal gap of the outer ring (360 when it is empty)
    support_mode (m,) int8 — codes into SUPPORT_MODES: how an accepted candidate is supported
    scan_border (n,) bool — cloud points on a scan border (all False for a complete cloud)
    unit_scan_border (u,) bool — the unit's disc holds a scan-border point
    ridge_fallback : the units include convex ridges because without them no triple of units
    was in force closure (``extract.strip_ridge: fallback``)
    reserve_positions (v, 3) m, reserve_normals (v, 3) unit outward, reserve_candidate (v,)
    int64 — the convex-ridge units a small space holds in reserve (``extract.ridge_reserve``):
    placed as the units are, not among them; empty when there are none
    """

    points: np.ndarray
    normals: np.ndarray
    normals_source: str
    radius: float
    spacing: float
    candidates: np.ndarray
    reason: np.ndarray
    unit_positions: np.ndarray
    unit_normals: np.ndarray
    unit_candidate: np.ndarray
    centroid: np.ndarray
    object_radius: float
    n_neighbours: np.ndarray
    planarity: np.ndarray
    normal_spread_deg: np.ndarray
    centroid_offset: np.ndarray
    max_gap_deg: np.ndarray
    support_mode: np.ndarray
    scan_border: np.ndarray
    unit_scan_border: np.ndarray
    ridge_fallback: bool = False
    reserve_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reserve_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reserve_candidate: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def n_units(self) -> int:
        return len(self.unit_positions)

    def support_counts(self) -> dict[str, int]:
        """Units per support mode (disc, strip, scan-border)."""
        modes = self.support_mode[self.unit_candidate]
        counts = np.bincount(modes, minlength=len(SUPPORT_MODES))
        return {name: int(c) for name, c in zip(SUPPORT_MODES, counts, strict=True)}

    def reason_counts(self) -> dict[str, int]:
        counts = np.bincount(self.reason, minlength=len(REASONS))
        return {name: int(c) for name, c in zip(REASONS, counts, strict=True)}


def check_cloud(points: np.ndarray, normals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Validated float64 copies; one-line :class:`InputError` for wrong shapes or values."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"cloud points have shape {points.shape}, expected (n, 3)")
    if len(points) == 0:
        raise InputError("the cloud is empty (expected at least one point)")
    if not np.isfinite(points).all():
        bad = int((~np.isfinite(points).all(1)).sum())
        raise InputError(f"{bad} of {len(points)} cloud points are NaN or infinite")
    if normals is None:
        raise InputError("the cloud has no normals (estimate them first)")
    normals = np.asarray(normals, dtype=float)
    if normals.shape != points.shape:
        raise InputError(f"normals have shape {normals.shape}, expected {points.shape}")
    norm = np.linalg.norm(normals, axis=1)
    if not np.isfinite(norm).all() or (norm < 1e-9).any():
        raise InputError("some cloud normals are zero, NaN or infinite (expected unit vectors)")
    return points, normals / norm[:, None]


def _tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (m, 3) spanning the plane ⊥ each n (m, 3)."""
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(n, e1)


def surface_height(dist: np.ndarray, u: np.ndarray, v: np.ndarray, query: np.ndarray,
                   m: int, slopes: bool = False):
    """(m,) m: the height of the surface under each candidate, along n̄.

    The intercept a of the least-squares quadric h = a + b·u + c·v + d·u² + e·uv + f·v² over
    the candidate's neighbourhood (``dist (P,)`` heights, ``u, v (P,)`` in-plane coordinates,
    m). ``a`` is 0 on a noise-free cloud of any smooth patch (a sphere, a rod, a saddle) and
    minus the candidate's own noise on a scan, so that a unit sits on the surface and not on
    one noisy sample of it. A neighbourhood too thin for the fit keeps a = 0.
    """
    feats = (np.ones_like(u), u, v, u * u, u * v, v * v)
    a = np.empty((m, 6, 6))
    for r in range(6):
        for c in range(r, 6):
            a[:, r, c] = a[:, c, r] = np.bincount(query, feats[r] * feats[c], minlength=m)
    b = np.stack([np.bincount(query, f * dist, minlength=m) for f in feats], 1)
    # Scale-free conditioning test: the fit needs the neighbourhood to span both directions.
    scale = np.maximum(np.abs(a).max(axis=(1, 2)), 1e-300)
    ok = np.linalg.cond(a / scale[:, None, None]) < 1e10
    coef = np.zeros((m, 6))
    if ok.any():
        coef[ok] = np.linalg.solve(a[ok], b[ok][:, :, None])[:, :, 0]
    return (coef[:, 0], coef[:, 1:3]) if slopes else coef[:, 0]


def evaluate_candidates(
    points: np.ndarray,
    normals: np.ndarray,
    candidates: np.ndarray,
    radius: float,
    cfg: ExtractConfig,
    tree: cKDTree | None = None,
    border: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The criteria for every candidate at once (vectorised over all neighbour pairs).

    border : (n,) bool or None — cloud points on a scan border (see :mod:`fgs.extract.borders`).
    Returns ``reason (m,) int8``, ``unit_normal (m, 3)``, ``support_mode (m,) int8`` (codes
    into SUPPORT_MODES, meaningful for accepted candidates), ``scan_border (m,) bool`` (the
    disc holds a scan-border point) and the statistics of :class:`FingertipSpace`
    (``n_neighbours``, ``planarity``, ...), each ``(m,)``.
    """
    m = len(candidates)
    p_c, n_c = points[candidates], normals[candidates]
    nb = radius_neighbourhoods(p_c, points, radius, tree)
    q, j = nb.query, nb.index
    facing = np.einsum("ij,ij->i", normals[j], n_c[q]) > cfg.facing_min_cos
    q, j = q[facing], j[facing]
    count = np.bincount(q, minlength=m)
    safe = np.maximum(count, 1)[:, None]

    mean_n = segment_sum(normals[j], q, m)
    length = np.linalg.norm(mean_n, axis=1, keepdims=True)
    unit_n = np.where(length > 1e-12, mean_n / np.where(length > 0, length, 1.0), n_c)

    rel = points[j] - p_c[q]
    dist = np.einsum("ij,ij->i", rel, unit_n[q])
    mean_d = segment_sum(dist, q, m) / safe[:, 0]
    var_d = np.maximum(segment_sum(dist**2, q, m) / safe[:, 0] - mean_d**2, 0.0)
    planarity = np.sqrt(var_d) / radius

    cos = np.clip(np.einsum("ij,ij->i", normals[j], unit_n[q]), -1.0, 1.0)
    spread = np.degrees(np.sqrt(segment_sum(np.arccos(cos) ** 2, q, m) / safe[:, 0]))

    flat = rel - dist[:, None] * unit_n[q]
    offset = np.linalg.norm(segment_sum(flat, q, m) / safe, axis=1) / radius
    e1, e2 = _tangent_basis(unit_n)
    rho = np.linalg.norm(flat, axis=1)
    ring = rho >= cfg.support_ring_inner * radius
    az = np.arctan2(np.einsum("ij,ij->i", flat[ring], e2[q[ring]]),
                    np.einsum("ij,ij->i", flat[ring], e1[q[ring]]))
    gap, gap_mid = max_gaps(q[ring], az, m)
    height, slope = surface_height(dist, np.einsum("ij,ij->i", flat, e1[q]),
                                   np.einsum("ij,ij->i", flat, e2[q]), q, m, slopes=True)
    if not cfg.unit_on_fit:
        height = np.zeros(m)
    gap_deg = np.degrees(gap)

    reason = np.full(m, ACCEPTED, np.int8)
    mode = np.full(m, DISC, np.int8)
    unsupported = (offset > cfg.support_centroid_max) | (gap_deg > 360.0 / cfg.support_sectors)
    touches = np.zeros(m, bool)
    if border is not None and cfg.support:
        centroid_vec = segment_sum(flat, q, m)
        waived, touches = border_on_gap_side(flat, q, np.asarray(border, bool)[j], m, gap_mid,
                                             gap, e1, e2, centroid_vec)
        mode[unsupported & waived] = SCAN_BORDER
        unsupported &= ~waived
    # Assign in reverse priority so the first failing criterion wins.
    if cfg.support:
        reason[unsupported] = SUPPORT
    reason[spread > cfg.normal_spread_max_deg] = NORMAL
    reason[planarity > cfg.planarity_max] = PLANARITY
    reason[count < cfg.min_points_per_disc] = SPARSE
    if cfg.strip:
        strip = strip_support(flat, dist, q, m, unit_n, radius, cfg)["ok"]
        rescued = strip & (reason != ACCEPTED)
        reason[rescued] = ACCEPTED
        mode[rescued] = STRIP
    if border is not None and cfg.border_normal_fit:
        # At a scan border the disc holds only the side facing the camera, so its mean normal
        # leans towards the camera; the normal of the fitted surface at the unit (the
        # quadric's slopes b, c at u = v = 0) does not.
        tilt = unit_n - slope[:, :1] * e1 - slope[:, 1:] * e2
        tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
        unit_n = np.where(touches[:, None], tilt, unit_n)
    return {"reason": reason, "unit_normal": unit_n, "n_neighbours": count.astype(np.int64),
            "planarity": planarity, "normal_spread_deg": spread, "centroid_offset": offset,
            "max_gap_deg": gap_deg, "support_mode": mode, "scan_border": touches,
            "surface_height": height}


def extract_units(
    points: np.ndarray,
    normals: np.ndarray,
    radius: float,
    cfg: ExtractConfig,
    *,
    normals_source: str = "given",
    rng: np.random.Generator | None = None,
    scan_border: np.ndarray | None = None,
    closure: Callable[[np.ndarray, np.ndarray, np.ndarray, float], bool] | None = None,
) -> FingertipSpace:
    """The fingertip space of a cloud for a disc of ``radius`` (m).

    points : (n, 3) float64, m, object frame ; normals : (n, 3) unit outward
    rng    : draws the Poisson-disk candidate subset (default: a fixed generator, seed 0)
    scan_border : (n,) bool — points where a partial scan's surface goes on unseen
    (:func:`fgs.extract.borders.scan_border`); None for a complete cloud
    closure : ``(unit_positions (u, 3), unit_normals (u, 3), centroid (3,), object_radius)
    -> bool``, whether some triple of those units can be in force closure
    (:func:`fgs.extract.pipeline.closure_test`). With ``extract.strip_ridge: fallback`` the
    candidates are judged without convex ridges, and again with them when that is False
    (None: ``fallback`` is ``never``).
    """
    points, normals = check_cloud(points, normals)
    if scan_border is not None:
        scan_border = np.asarray(scan_border, bool)
        if scan_border.shape != (len(points),):
            raise InputError(f"scan_border has shape {scan_border.shape}, expected "
                             f"({len(points)},)")
    if not radius > 0:
        raise InputError(f"fingertip radius {radius} m must be > 0")
    rng = rng if rng is not None else np.random.default_rng(0)
    centroid = points.mean(axis=0)
    object_radius = float(np.linalg.norm(points - centroid, axis=1).max())
    spacing = cfg.spacing_factor * radius
    tree = cKDTree(points)
    candidates = poisson_disk_subsample(points, spacing, rng, normals, tree=tree)
    fallback = cfg.strip_ridge == "fallback"
    judged = dataclasses.replace(cfg, strip_ridge="never") if fallback else cfg
    res = evaluate_candidates(points, normals, candidates, radius, judged, tree, scan_border)
    widened = False
    reserve = np.zeros(0, np.int64)
    wide = None
    if fallback and closure is not None:
        accepted = res["reason"] == ACCEPTED
        closes = closure(_unit_positions(points, candidates, res, accepted),
                         res["unit_normal"][accepted], centroid, object_radius)
        # a space the closure test enumerates (beyond it every space is taken to close) keeps
        # its ridges in reserve: a closing triple is no proof that the hand can take one
        small = int(accepted.sum()) <= ENUMERATE_CONTACTS and cfg.ridge_reserve
        if not closes or small:
            wide = evaluate_candidates(points, normals, candidates, radius,
                                       dataclasses.replace(cfg, strip_ridge="always"), tree,
                                       scan_border)
            gained = (wide["reason"] == ACCEPTED) & ~accepted
            if not closes:
                log.info("no force-closure triple among the %d units; convex ridges "
                         "(extract.strip_ridge: fallback) add %d", int(accepted.sum()),
                         int(gained.sum()))
                if gained.any():
                    res, widened = wide, True
            elif gained.any():
                reserve = np.flatnonzero(gained)
                log.info("%d convex-ridge units held in reserve for the %d units "
                         "(extract.ridge_reserve)", len(reserve), int(accepted.sum()))
    accepted = np.flatnonzero(res["reason"] == ACCEPTED)
    modes = np.bincount(res["support_mode"][accepted], minlength=len(SUPPORT_MODES))
    log.info("%d points, %d candidates at %.4g m, %d units (%s)", len(points), len(candidates),
             spacing, len(accepted),
             ", ".join(f"{k} {v}" for k, v in zip(SUPPORT_MODES, modes, strict=True)))
    return FingertipSpace(
        points=points, normals=normals, normals_source=normals_source, radius=float(radius),
        spacing=float(spacing), candidates=candidates.astype(np.int64), reason=res["reason"],
        unit_positions=_unit_positions(points, candidates, res, accepted),
        unit_normals=res["unit_normal"][accepted],
        unit_candidate=accepted.astype(np.int64), centroid=centroid,
        object_radius=object_radius, n_neighbours=res["n_neighbours"],
        planarity=res["planarity"], normal_spread_deg=res["normal_spread_deg"],
        centroid_offset=res["centroid_offset"], max_gap_deg=res["max_gap_deg"],
        support_mode=res["support_mode"],
        scan_border=scan_border if scan_border is not None else np.zeros(len(points), bool),
        unit_scan_border=res["scan_border"][accepted], ridge_fallback=widened,
        reserve_positions=(_unit_positions(points, candidates, wide, reserve) if len(reserve)
                           else np.zeros((0, 3))),
        reserve_normals=wide["unit_normal"][reserve] if len(reserve) else np.zeros((0, 3)),
        reserve_candidate=reserve.astype(np.int64),
    )


def _unit_positions(points: np.ndarray, candidates: np.ndarray, res: dict,
                    accepted: np.ndarray) -> np.ndarray:
    """(u, 3) m: the ``accepted`` candidates (indices or mask) moved along their unit normal
    onto the fitted surface (:func:`surface_height`)."""
    return (points[candidates[accepted]]
            + res["surface_height"][accepted, None] * res["unit_normal"][accepted])
