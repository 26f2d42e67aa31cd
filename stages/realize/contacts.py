"""The contact model of realization: where the simulated pads touch the object.

Read at one simulator state: each pad's patch contact (its face probes projected onto the object
and weighted by their distance, :func:`patch_contacts`), the realized contact (that patch where
the face lies flush, else the exact closest point of the pad link, :func:`simulated_contacts`),
and the whole state's contacts, touching links and penetration (:func:`evaluate_state`). The
descent (:mod:`fgs.realize.descent`) steers onto these contacts and the stable test judges them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fgs.realize.config import RealizeConfig
from fgs.realize.handspec import HandSpec

#: pad-face probes are projected onto the object up to this far (m)
PAD_REACH = 0.004
#: a pad face with at least this many probes on the surface lies flush (a patch contact)
FLUSH_PROBES = 3


@dataclass(frozen=True)
class StateEval:
    """contacts (3,3) m: the object point closest to each pad centre when the pad touches (NaN
    if not); pad_distance (3,) m signed (pad link to object); touching: link names within
    ``contact_distance``; max_penetration m >= 0; normals (3,3) unit, object frame: the
    simulator's contact normal at each touching pad's closest point, outward from the object
    (the direction of closest approach; NaN where the pad does not touch)."""

    contacts: np.ndarray
    pad_distance: np.ndarray
    touching: tuple[str, ...]
    max_penetration: float
    normals: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))


def pad_centres(world, spec: HandSpec, pad_rows: list[int]) -> np.ndarray:
    """(3,3) pad centres in the object frame at the world's current state."""
    frames = world.link_frames(pad_rows)
    return np.einsum("kij,kj->ki", frames[:, :3, :3], spec.pad_centres) + frames[:, :3, 3]


def patch_contacts(world, spec: HandSpec, pad_rows: list[int], sigma: float):
    """Where each pad's face touches: ``(contacts (3,3) m, weight (3,), flush (3,) int,
    nearest (3,) m)``.

    Every probe point of the pad face (``spec.pad_grid``) is projected onto the object; the
    contact is the mean of those projections weighted by ``exp(-((distance - nearest) /
    sigma)^2)`` (``nearest`` = the pad's smallest probe distance, so a pad hovering within the
    contact distance counts like one resting), so a flat pad on a face gives the centre of the
    patch and a tilted pad the middle of its touching edge. ``weight`` = sum of the weights (0:
    no part of the face is near), ``flush`` = probes within ``sigma / 2`` of the nearest one
    (several: the face lies on the surface over an area), ``nearest`` the smallest probe
    distance (inf when no probe is within :data:`PAD_REACH`).
    """
    frames = world.link_frames(pad_rows)
    m = len(spec.pad_grid)
    probes = np.einsum("kij,mj->kmi", frames[:, :3, :3], spec.pad_grid) + frames[:, None, :3, 3]
    dist, near = world.surface_points(probes.reshape(-1, 3), PAD_REACH)
    dist = dist.reshape(len(pad_rows), m)
    near = np.nan_to_num(near.reshape(len(pad_rows), m, 3))
    finite = np.isfinite(dist)
    nearest = np.where(finite, dist, np.inf).min(1, keepdims=True)
    rel = np.where(finite, dist - np.where(np.isfinite(nearest), nearest, 0.0), np.inf)
    w = np.exp(-((rel / sigma) ** 2))
    total = w.sum(1)
    c = np.einsum("km,kmi->ki", w, near) / np.where(total > 0, total, 1.0)[:, None]
    c[total <= 1e-12] = np.nan
    return c, total, (rel <= 0.5 * sigma).sum(1), nearest[:, 0]


def simulated_contacts(world, spec: HandSpec, pad_rows: list[int], links, tol: float):
    """(3,3) realized contact of each pad, object frame (NaN where unknown).

    The patch contact (:func:`patch_contacts`) when the pad face lies flush on the surface
    (at least :data:`FLUSH_PROBES` face probes within tol/2 of it); for a point-like touch — a
    curved surface, a corner, the tip round — the exact point where the pad link is closest
    to the object (a mean of probes would be biased towards the pad centre there).
    """
    c, _, flush, _ = patch_contacts(world, spec, pad_rows, tol)
    touch_pt = links.on_object[pad_rows]
    use_patch = (flush >= FLUSH_PROBES) | ~np.isfinite(touch_pt).all(1)
    return np.where(use_patch[:, None], c, touch_pt)


def evaluate_state(world, spec: HandSpec, palm2obj, joints, cfg: RealizeConfig) -> StateEval:
    """Contacts, touching links and penetration of the hand at one state."""
    world.set_state(palm2obj, joints)
    d = world.distances(cfg.contact_distance)
    pad_rows = [world.link_index(n) for n in spec.pad_links]
    sim_c = simulated_contacts(world, spec, pad_rows, d, cfg.contact_distance)
    touch = d.distance[pad_rows] <= cfg.contact_distance
    contacts = np.where(touch[:, None], sim_c, np.nan)
    touching = tuple(world.link_names[r] for r in np.flatnonzero(d.distance <= cfg.contact_distance))
    finite = d.distance[np.isfinite(d.distance)]
    pen = float(max(0.0, -finite.min())) if finite.size else 0.0
    n = np.asarray(d.normal, float)[pad_rows]
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    normals = np.where(touch[:, None] & np.isfinite(n).all(1, keepdims=True), n, np.nan)
    return StateEval(contacts, d.distance[pad_rows], touching, pen, normals)


__all__ = ["StateEval", "pad_centres", "patch_contacts", "simulated_contacts", "evaluate_state",
           "PAD_REACH", "FLUSH_PROBES"]
