"""Grasp quality Q: the Ferrari–Canny L1 measure ε over linearised Coulomb cones (docs/CONVENTIONS.md §5).

Conventions (fixed here, because ε depends on every one of them):

- Point contacts with Coulomb friction μ; each cone is linearised by k edges
  ``f_j = n_in + μ (cos θ_j t1 + sin θ_j t2)``, ``θ_j = 2π j / k``, j = 0 … k−1. The edges are
  **not normalised** (their normal component is 1, their length √(1 + μ²)).
- ``n_in`` is the **inward** contact normal (−the object's outward normal); the tangent basis is
  ``t1 = n_in × x̂`` normalised (``n_in × ŷ`` when ``|n_in,x| ≥ 0.9``), ``t2 = n_in × t1``.
  So the cone's rotation about its normal is fixed by the object frame.
- Wrench of an edge at contact p: ``w = [f, (p − c) × f / λ]`` with c the centre of mass (the cloud
  centroid) and λ the torque scale (the object radius L = max ‖p − c‖), so forces and torques are
  both unitless and of the same order.
- ε = radius of the largest origin-centred ball inside the convex hull of all contact wrenches
  (the L1 / "sum of unit normal forces" grasp wrench space). Force closure ⇔ ε > 0. A hull that is
  degenerate (does not span 6-D) or does not contain the origin strictly gives ε = 0, never an error.

Reference values (μ = 0.5, k = 8, λ = 1): unit sphere, three contacts at 120° on the equator, normals
inward: ε = 0.275925; every cone turned by π/8: 0.266737; unit-length edges: 0.246795; two antipodal
contacts on a cube: 0.

Two evaluators that agree (tests check it on random and symmetric grasps):

- :func:`epsilon_reference`, one grasp: qhull (``scipy.spatial.ConvexHull``) on all the wrenches,
  ε = min over facets of the facet's offset; ~1 ms per 3×8 grasp.
- :func:`epsilon`, a batch of grasps of **three** contacts given per contact ``(B, 3, k, 6)``:
  the facet enumeration of :mod:`fgs.quality.facets` (exact, vectorised, no qhull; ~30× faster).
  Other contact counts, or wrenches given flat as ``(B, m, 6)``, go to the reference one by one.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from fgs.errors import InputError
from fgs.quality.facets import EPS_ZERO, epsilon_polygons, polygons


def tangent_basis(inward_normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t1, t2)``, each (n, 3): t1 = n × x̂ normalised (n × ŷ when |n_x| ≥ 0.9), t2 = n × t1."""
    n = np.asarray(inward_normals, dtype=float)
    ref = np.zeros_like(n)
    near_x = np.abs(n[:, 0]) >= 0.9
    ref[~near_x, 0] = 1.0
    ref[near_x, 1] = 1.0
    t1 = np.cross(n, ref)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def cone_wrenches(
    positions: np.ndarray,
    inward_normals: np.ndarray,
    centroid: np.ndarray,
    torque_scale: float,
    mu: float,
    k: int,
    *,
    phase: float = 0.0,
    unit_edges: bool = False,
) -> np.ndarray:
    """The k edge wrenches of each contact's linearised friction cone.

    positions      : (n, 3) float64, m, object frame — contact points
    inward_normals : (n, 3) float64 unit, object frame — pointing into the object
    centroid       : (3,) float64, m — centre of mass c
    torque_scale   : λ, m (the object radius)
    phase          : rad, added to every θ_j (0 by convention; for studying the convention)
    unit_edges     : normalise every edge to length 1 (False by convention)
    Returns (n, k, 6) float64, unitless: ``[f, (p − c) × f / λ]`` per edge (module conventions).
    """
    p = np.asarray(positions, dtype=float)
    n = np.asarray(inward_normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise InputError(
            f"contact positions {p.shape} and normals {n.shape} must both be (n, 3)"
        )
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise InputError("contact positions or normals hold NaN or infinite values")
    if not torque_scale > 0:
        raise InputError(f"torque scale {torque_scale} must be > 0 (the object radius, m)")
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t1, t2 = tangent_basis(n)
    theta = 2.0 * np.pi * np.arange(k) / k + phase
    f = (n[:, None, :] + mu * (np.cos(theta)[None, :, None] * t1[:, None, :]
                               + np.sin(theta)[None, :, None] * t2[:, None, :]))
    if unit_edges:
        f /= np.linalg.norm(f, axis=-1, keepdims=True)
    arm = (p - np.asarray(centroid, dtype=float))[:, None, :]
    tau = np.cross(np.broadcast_to(arm, f.shape), f) / torque_scale
    return np.concatenate([f, tau], axis=-1)


def epsilon_reference(wrenches: np.ndarray, signed: bool = False) -> float:
    """ε of one grasp by qhull. ``wrenches : (m, 6)`` or ``(n, k, 6)``; returns ε ≥ 0.

    A hull that qhull cannot build (the wrenches span less than 6-D) has no interior: ε = 0.
    ``signed``: when the origin is outside the hull, return min over facets of the origin's
    signed distance (negative: how far beyond its most violated facet) instead of 0 — a
    measure of how far a grasp is from force closure, which the search uses as a slope.
    """
    w = np.asarray(wrenches, dtype=float).reshape(-1, 6)
    if len(w) < 7 or not np.isfinite(w).all():
        return 0.0
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    # scipy's facet equations are normal·x + offset <= 0 inside, with unit normals: the origin's
    # distance to a facet is -offset, negative when the origin lies outside.
    value = float(np.min(-hull.equations[:, -1]))
    if abs(value) < EPS_ZERO:  # round-off of a boundary case (fgs.quality.facets.EPS_ZERO)
        return 0.0
    return value if signed else max(0.0, value)


#: grasps per evaluation of the batched ε: its temporaries (chunk x 8³ candidates, 8 bytes each)
#: then stay in a core's cache. The results do not depend on it (each grasp is its own row);
#: measured on 4 096 waschmittel r1 triples, one core: 129 µs per grasp at 64, 137 at 128, 189
#: at 256, 165 at 32 (medians of 6)
CHUNK = 64


def epsilon(wrenches: np.ndarray, chunk: int = CHUNK, signed: bool = False) -> np.ndarray:
    """ε of a batch of grasps.

    wrenches : (B, n, k, 6) per-contact cone wrenches (fast exact path when n = 3), or
               (B, m, 6) flat (reference evaluator per grasp)
    Returns (B,) float64, ε ≥ 0 (0 when not force closure).
    """
    w = np.asarray(wrenches, dtype=float)
    if w.ndim == 4 and w.shape[-1] == 6 and w.shape[1] == 3 and w.shape[2] >= 3:
        out = np.empty(len(w))
        for s in range(0, len(w), chunk):
            out[s:s + chunk] = epsilon_polygons(polygons(w[s:s + chunk]), w[s:s + chunk],
                                                signed=signed)
        return out
    if w.ndim == 4 and w.shape[-1] == 6:
        w = w.reshape(len(w), -1, 6)
    if w.ndim != 3 or w.shape[-1] != 6:
        raise InputError(f"wrenches have shape {w.shape}, expected (B, n, k, 6) or (B, m, 6)")
    return np.array([epsilon_reference(g, signed=signed) for g in w], dtype=float)


#: contact sets up to this many contacts are searched exhaustively for a force-closure triple
#: (C(64, 3) = 41 664 triples at most); larger ones are taken to hold one
#: (:meth:`fgs.plan.space.SearchSpace.closure_exists`, the extraction's ridge fallback)
ENUMERATE_CONTACTS = 64


def narrowed_friction(mu: float, margin: float) -> float:
    """The friction coefficient whose cone, about a normal n, lies inside the cone of ``mu``
    about every normal within ``margin`` (rad) of n: tan(atan μ − margin), 0 once the margin
    reaches the cone's half-angle. Q > 0 with it is force closure whatever normals within the
    margin the contacts turn out to have (exactly for circular cones; the linearised cones of
    ``k`` edges differ from theirs by the factor cos(π/k) on μ)."""
    if float(margin) <= 0:
        return float(mu)  # exactly: tan(atan(mu)) need not round back to mu
    return float(np.tan(max(np.arctan(float(mu)) - float(margin), 0.0)))


def closes(eps: np.ndarray, q_min: float = 0.0) -> np.ndarray:
    """(n,) bool: ε ``eps (n,)`` in force closure with the margin ``q_min``: ε > 0 and
    ε ≥ ``q_min`` (0: force closure alone)."""
    eps = np.asarray(eps, dtype=float)
    return (eps > 0) & (eps >= q_min)


def first_closure(quality, triples: np.ndarray, chunk: int = 512,
                  q_min: float = 0.0) -> tuple[bool, int]:
    """``(exists, checked)``: whether some of ``triples (T, 3)`` (contact ids) has ε > 0 and
    ε ≥ ``q_min`` under ``quality (B, 3) -> (B,)``, and how many were evaluated to decide it.
    The triples are taken in strided chunks spread over the whole list and the search stops at
    the first chunk with force closure, so only a set without it pays for every triple."""
    triples = np.asarray(triples, dtype=np.int64).reshape(-1, 3)
    parts = max(1, -(-len(triples) // chunk))
    checked = 0
    for start in range(parts):
        part = triples[start::parts]
        checked += len(part)
        if closes(quality(part), q_min).any():
            return True, checked
    return False, checked


def cap_radius(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(B,) rad: the angular radius of the smallest spherical cap holding the unit vectors
    ``a, b, c (B, 3)``. As for the smallest circle of three points: the cap on the farthest
    pair as diameter when it holds the third vector, else the cap through all three (its
    centre the normal of their plane, on their side); π/2 or more when no open hemisphere
    holds them."""
    a, b, c = (np.asarray(v, dtype=float).reshape(-1, 3) for v in (a, b, c))

    def angle(u, v):
        return np.arccos(np.clip(np.einsum("bi,bi->b", u, v), -1.0, 1.0))

    best = np.full(len(a), np.inf)
    for u, v, w in ((a, b, c), (a, c, b), (b, c, a)):
        m = u + v
        norm = np.linalg.norm(m, axis=1)
        m = m / np.maximum(norm, 1e-300)[:, None]
        r = 0.5 * angle(u, v)
        holds = (norm > 1e-12) & (angle(m, w) <= r + 1e-12)
        best = np.where(holds & (r < best), r, best)
    centre = np.cross(a - c, b - c)
    centre /= np.maximum(np.linalg.norm(centre, axis=1), 1e-300)[:, None]
    centre *= np.where(np.einsum("bi,bi->b", centre, a) < 0, -1.0, 1.0)[:, None]
    return np.where(np.isfinite(best), best, angle(centre, a))


def may_close(inward_normals: np.ndarray, mu: float) -> np.ndarray:
    """(B,) bool: a necessary condition of force closure for three contacts with inward normals
    ``(B, 3, 3)`` and friction ``mu``, false only where ε = 0 for certain. Each cone lies within
    the circular cone of half-angle α = atan(μ) about its normal (its edges are on it), so when
    one cap of radius 90° − α holds all three normals, a direction d exists (the cap's centre,
    negated) that no contact force has a positive component along: the forces alone do not
    span, whatever the torques. ~1 µs per triple against ~120 µs for ε; on a single view's
    units it rules out 94–98 % of the admissible triples (docs/plan.md, "Sparse closure")."""
    n = np.asarray(inward_normals, dtype=float).reshape(-1, 3, 3)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    limit = 0.5 * np.pi - np.arctan(mu)
    return cap_radius(n[:, 0], n[:, 1], n[:, 2]) >= limit - 1e-9


def plane_may_close(points: np.ndarray, inward_normals: np.ndarray, mu: float) -> np.ndarray:
    """(B,) bool: a second necessary condition of force closure for three hard contacts at
    ``points (B, 3, 3)`` m with inward normals ``inward_normals (B, 3, 3)`` and friction ``mu``,
    false only where ε = 0 for certain. In an equilibrium of forces at three non-collinear
    points, the torque about the line through two of them is the third force's alone, so each
    force lies in the points' plane. Force closure needs such an equilibrium with every contact
    pushing, so every cone must meet that plane beyond its apex; each cone lies within the
    circular cone of half-angle atan(μ) about its normal, so a normal more than atan(μ) out of
    the plane rules closure out. Collinear points (no plane) are not ruled out. ~0.4 µs per
    triple; on plane r1's units it keeps 19 % of random admissible triples, where
    :func:`may_close` keeps 60 % (docs/fit.md, "Plane r1's rounds, twenty-ninth session")."""
    p = np.asarray(points, dtype=float).reshape(-1, 3, 3)
    n = np.asarray(inward_normals, dtype=float).reshape(-1, 3, 3)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    axis = np.cross(e1, e2)
    size = np.linalg.norm(axis, axis=1)
    flat = size <= 1e-9 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    axis = axis / np.where(flat, 1.0, size)[:, None]
    out_of_plane = np.abs(np.einsum("bi,bki->bk", axis, n))
    return flat | (out_of_plane <= np.sin(np.arctan(mu)) + 1e-9).all(axis=1)


def cap_radius_reference(a: np.ndarray, b: np.ndarray, c: np.ndarray,
                         grid: int = 200) -> float:
    """Scalar reference of :func:`cap_radius` for one triple, by its definition: the smallest
    largest angle from a centre to the three vectors, the centre searched over a fine grid of
    the sphere and then refined (Nelder–Mead); approximate, to ~1e-6 rad."""
    from scipy.optimize import minimize

    vs = np.array([a, b, c], dtype=float)

    def worst(x):
        d = np.array([np.cos(x[0]) * np.cos(x[1]), np.sin(x[0]) * np.cos(x[1]), np.sin(x[1])])
        return float(np.max(np.arccos(np.clip(vs @ d, -1.0, 1.0))))

    lon, lat = np.meshgrid(np.linspace(-np.pi, np.pi, grid), np.linspace(-np.pi / 2, np.pi / 2,
                                                                        grid // 2))
    start = min(zip(lon.ravel(), lat.ravel(), strict=True), key=worst)
    res = minimize(worst, np.array(start), method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
    return float(res.fun)


def unordered_triples(positions: np.ndarray, min_distance: float) -> np.ndarray:
    """``(T, 3) int64``: every unordered triple of the contacts ``positions (n, 3)`` (m) whose
    pairwise distances are all ≥ ``min_distance`` (Q is a function of the contact set)."""
    from itertools import combinations

    p = np.asarray(positions, dtype=float)
    tri = np.array(list(combinations(range(len(p)), 3)), dtype=np.int64).reshape(-1, 3)
    d = np.linalg.norm(p[tri[:, [0, 0, 1]]] - p[tri[:, [1, 2, 2]]], axis=-1)
    return tri[d.min(axis=1, initial=np.inf) >= min_distance] if len(tri) else tri


class GraspQuality:
    """Per-unit precomputed cone wrenches, so a search evaluates a grasp by indexing.

    positions, outward_normals : (u, 3) float64, m / unit, object frame — the candidate contacts
    centroid (3,), torque_scale λ (m), mu, k: the module conventions.
    """

    def __init__(self, positions: np.ndarray, outward_normals: np.ndarray, centroid: np.ndarray,
                 torque_scale: float, mu: float = 0.5, k: int = 8) -> None:
        self.inward = -np.asarray(outward_normals, dtype=float)
        self.positions = np.asarray(positions, dtype=float)
        self.mu = float(mu)
        self.unit_wrenches = cone_wrenches(positions, self.inward, centroid, torque_scale, mu, k)
        # Each unit's cone as a wrench-space polygon, so a grasp only gathers three of them.
        self.polygons = polygons(self.unit_wrenches)
        self.evaluations = 0

    def may_close(self, units: np.ndarray) -> np.ndarray:
        """(B,) bool of triples ``units (B, 3)``: :func:`may_close` of their normals (False:
        ε = 0 for certain, without evaluating it; not counted as evaluations)."""
        return may_close(self.inward[np.asarray(units, dtype=np.int64)], self.mu)

    def plane_may_close(self, units: np.ndarray) -> np.ndarray:
        """(B,) bool of triples ``units (B, 3)``: :func:`plane_may_close` of their contacts
        (False: ε = 0 for certain, without evaluating it)."""
        u = np.asarray(units, dtype=np.int64)
        return plane_may_close(self.positions[u], self.inward[u], self.mu)

    def __call__(self, units: np.ndarray, chunk: int = CHUNK, signed: bool = False) -> np.ndarray:
        """ε of contact sets ``units : (B, n) int`` (indices into the contacts) -> (B,)
        (``signed``: see :func:`epsilon_reference`)."""
        units = np.asarray(units, dtype=np.int64)
        self.evaluations += len(units)
        if units.ndim != 2 or units.shape[1] != 3:
            return epsilon(self.unit_wrenches[units], signed=signed)
        out = np.empty(len(units))
        for s in range(0, len(units), chunk):
            part = units[s:s + chunk]
            out[s:s + chunk] = epsilon_polygons(self.polygons.take(part), self.unit_wrenches[part],
                                                signed=signed)
        return out


__all__ = ["tangent_basis", "cone_wrenches", "epsilon", "epsilon_reference", "GraspQuality",
           "cap_radius", "cap_radius_reference", "may_close", "plane_may_close", "closes",
           "first_closure", "narrowed_friction",
           "unordered_triples", "ENUMERATE_CONTACTS"]
