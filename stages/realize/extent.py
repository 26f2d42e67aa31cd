"""The extent of a pad's contact: the segment it lies along on the object, for Q of a realized
grasp (``realize.contact_extent: line``; docs/realize.md, "Line contacts").

A Barrett distal link's contact surface — the inner face and the tip round — is swept straight
across the finger's 23 mm width. Resting on a flat part, or along a cylinder's axis, it touches
along a line across the finger, not at a point; the simulator's closest point between link and
object is then any point of that line, and a grasp whose force closure hangs on which one (a
pinch across a thin plate: the thumb must push within a millimetre of the line between the
other two) comes out stable or not by chance. A rigid line contact with friction transmits any
wrench of the friction cones of its points, and those are the cones of its two ends (a wrench
is linear in the point it acts at), so the line enters Q as point contacts at its ends, beside
the contact itself.

The segment is found from the object's distances alone: probes along the finger's across axis
from the contact point out to each edge of the pad, the contiguous run of them through the
contact that lies within ``tolerance`` of the surface. On a convex curve across the axis the
run shrinks to the contact (radius 30 mm, 0.1 mm: ±2.4 mm); past the object's edge it stops.

:func:`segment_run` is the pure kernel (vectorised over fingers; :func:`segment_run_reference`
is its scalar twin); :func:`line_ends` asks a world (duck-typed: ``link_frames(rows)``,
``surface_points(points, threshold)``) for the distances.
"""

from __future__ import annotations

import numpy as np

#: probes per finger across the pad (odd: the middle one is the contact itself)
PROBES = 13


def segment_run(on: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (F,) int64: the first and last probe of the contiguous run of ``on (F, m)``
    (bool, m odd) through the middle probe ``m // 2``; lo = hi = m // 2 where the middle probe
    is not on."""
    on = np.asarray(on, bool)
    m = on.shape[1]
    mid = m // 2
    idx = np.arange(m)
    # a probe belongs to the run when every probe between it and the middle is on
    left = np.flip(np.logical_and.accumulate(np.flip(on[:, : mid + 1], 1), axis=1), 1)
    right = np.logical_and.accumulate(on[:, mid:], axis=1)
    lo = np.where(left, idx[: mid + 1], m).min(1)
    hi = np.where(right, idx[mid:], -1).max(1)
    off = ~on[:, mid]
    lo[off], hi[off] = mid, mid
    return lo.astype(np.int64), hi.astype(np.int64)


def segment_run_reference(on: np.ndarray) -> tuple[int, int]:
    """:func:`segment_run` of one finger ``on (m,)``, by walking out from the middle."""
    on = list(np.asarray(on, bool))
    mid = len(on) // 2
    if not on[mid]:
        return mid, mid
    lo = hi = mid
    while lo > 0 and on[lo - 1]:
        lo -= 1
    while hi < len(on) - 1 and on[hi + 1]:
        hi += 1
    return lo, hi


def line_ends(world, pad_rows, across_local: np.ndarray, width: float, contacts: np.ndarray,
              tolerance: float, closest=None, origin: np.ndarray | None = None) -> np.ndarray:
    """``(F, 2, 3)`` m, object frame: the ends of each pad's contact segment (both the contact
    itself where it touches at a point; NaN where the pad does not touch).

    pad_rows     : the world's rows of the pads' links, F of them
    across_local : (3,) unit, the across axis of the pad face in its link's frame
    width        : m, the pad's width across
    contacts     : (F, 3) m, each pad's contact point on the object (NaN: not touching)
    tolerance    : m, a probe lies on the surface when it is within this of it, beyond the
                   contact's own distance
    closest      : ``points (n, 3) -> (distance (n,), closest (n, 3))`` to the object's surface
                   in one call (e.g. :meth:`fgs.realize.surface.SurfaceNormals.closest`);
                   None: the world's ``surface_points`` within the pad's width
    origin       : (3,) m, link frame: a point of the pad's centre line; the probes then stop
                   at the pad's own edges, ``width / 2`` across from it (None: they span
                   ``width`` centred on the contact)
    """
    c = np.asarray(contacts, float)
    out = np.full((len(c), 2, 3), np.nan)
    touching = np.isfinite(c).all(1)
    if not touching.any():
        return out
    frames = world.link_frames(list(pad_rows))
    across = np.asarray(across_local, float)
    axis = np.einsum("fij,j->fi", frames[:, :3, :3], across)
    mid = PROBES // 2
    # the probes' offsets along the axis, (F, PROBES): the contact in the middle, the ends at
    # the pad's own edges (or width / 2 either side of the contact without its origin)
    w = np.zeros(len(c))
    if origin is not None:
        local = np.einsum("fji,fj->fi", frames[:, :3, :3], np.nan_to_num(c) - frames[:, :3, 3])
        w = np.clip((local - np.asarray(origin, float)) @ across, -width / 2, width / 2)
    frac = np.linspace(0.0, 1.0, mid + 1)
    t = np.concatenate([(-width / 2 - w)[:, None] * frac[::-1][None, :-1],
                        (width / 2 - w)[:, None] * frac[None, :]], 1)
    probes = c[:, None, :] + t[:, :, None] * axis[:, None, :]
    probes[~touching] = 0.0
    dist, near = (world.surface_points(probes.reshape(-1, 3), width) if closest is None
                  else closest(probes.reshape(-1, 3)))
    dist = dist.reshape(len(c), PROBES)
    near = near.reshape(len(c), PROBES, 3)
    on = np.isfinite(dist) & (dist <= dist[:, mid:mid + 1] + tolerance)
    on[:, mid] = True  # the contact itself, whatever the probe's rounding
    lo, hi = segment_run(on)
    rows = np.arange(len(c))
    ends = np.stack([near[rows, lo], near[rows, hi]], 1)
    # the middle probe stands for the contact point itself (its projection may differ by the
    # probe's rounding)
    ends[lo == mid, 0] = c[lo == mid]
    ends[hi == mid, 1] = c[hi == mid]
    out[touching] = ends[touching]
    return out


def extent_contacts(contacts: np.ndarray, ends: np.ndarray,
                    normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(positions (n, 3), normals (n, 3))``: the point contacts that stand for pads with
    contact points ``contacts (F, 3)``, contact segments ``ends (F, 2, 3)`` and outward normals
    ``normals (F, 3)``: each contact, and each end of its segment that is not the contact
    itself. They include the point model's contacts, so Q can only grow."""
    c = np.asarray(contacts, float)
    e = np.asarray(ends, float)
    nrm = np.asarray(normals, float)
    pts, ns = [], []
    for f in range(len(c)):
        pts.append(c[f])
        ns.append(nrm[f])
        for end in e[f]:
            if np.isfinite(end).all() and np.linalg.norm(end - c[f]) > 1e-6:
                pts.append(end)
                ns.append(nrm[f])
    return np.array(pts, float).reshape(-1, 3), np.array(ns, float).reshape(-1, 3)


def segment_lengths(ends: np.ndarray) -> np.ndarray:
    """(F,) m: the length of each contact segment of ``ends (F, 2, 3)`` (NaN: no contact)."""
    e = np.asarray(ends, float)
    return np.linalg.norm(e[:, 1] - e[:, 0], axis=-1)
