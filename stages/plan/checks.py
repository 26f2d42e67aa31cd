"""Final checks of a round's hypothesis (docs/CONVENTIONS.md §6): (a) Q > 0, (b) R below its threshold,
(c) the hand, posed from the nearest reachability sample aligned to the contacts, is free of
collision with the object's cloud except at the pads.

The alignment is realization step 1 (docs/CONVENTIONS.md §7): the rigid transform palm2obj that best maps
the sample's pad centres and pad normals onto the contacts and the *inward* contact normals
(a pad's normal points out of the pad, into the object: pad normal = −object normal).

The planner only has the cloud, so collision is judged on cloud points: a point deeper than
``margin`` inside the collision shape of a checked link collides. Which links are checked
(``links``): ``palm`` — the palm and the knuckles, the links that realization's step 2 (opening
the colliding fingers) cannot move out of the object, so a collision there dooms the
hypothesis (the default); ``non_fingertip`` — every link but the distal ones (the literal
reading of "collision-free apart from the fingertips"); ``none`` — check (c) is skipped (for
studying the search without the hand's geometry). Points within ``clearance`` of a
contact are ignored: a pad that the rigid fit places a few millimetres off drags the
neighbouring link into the surface there without that being a collision of the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgs.geometry.transforms import apply, fit_rigid, invert

REASONS = ("", "no_force_closure", "residual", "collision")


@dataclass(frozen=True)
class Alignment:
    """palm2obj (4, 4); joints (8,) rad; deepest penetration of a non-fingertip link (m, ≥ 0);
    that link's index when it exceeds the margin (−1 when free)."""

    palm2obj: np.ndarray
    joints: np.ndarray
    penetration: float
    link: int


class FinalCheck:
    """Checks (a)–(c) against one reachability set, hand and cloud.

    reach_set     : :class:`fgs.reach.core.ReachSet` (joints, pad_centres, pad_normals, palm frame)
    hand          : :class:`fgs.hand.HandModel` (``fk``, ``signed_distance``)
    cloud         : (n, 3) float64, m, object frame
    residual_max  : threshold of check (b)
    margin        : m, penetration tolerated by check (c)
    clearance     : m, cloud points this close to a contact are ignored by check (c)
    max_points    : the cloud is thinned to at most this many points (regular stride) for (c)
    links         : ``palm`` or ``non_fingertip``, the links check (c) tests (module docstring)
    """

    def __init__(self, reach_set, hand, cloud: np.ndarray, *, residual_max: float,
                 margin: float, clearance: float, max_points: int = 6000,
                 links: str = "palm") -> None:
        self.reach_set = reach_set
        self.hand = hand
        pts = np.asarray(cloud, dtype=float)
        stride = max(1, int(np.ceil(len(pts) / max_points)))
        self.cloud = pts[::stride]
        self.residual_max = float(residual_max)
        self.margin = float(margin)
        self.clearance = float(clearance)
        flexed = {hand.joints[j].child for f in hand.fingers for j in (f.proximal, f.distal)}
        if links == "palm":
            skip = flexed | set(hand.pad_links)
        elif links == "non_fingertip":
            skip = set(hand.pad_links)
        elif links == "none":
            skip = set(range(hand.n_links))
        else:
            raise ValueError(f"unknown collision link set {links!r} (palm, non_fingertip, none)")
        self.checked = np.array([i for i in range(hand.n_links) if i not in skip], dtype=np.int64)

    @classmethod
    def from_config(cls, reach_set, hand, cloud: np.ndarray, cfg) -> FinalCheck:
        """The checks as ``cfg`` (a :class:`fgs.plan.config.PlanConfig`) sets them."""
        return cls(reach_set, hand, cloud, residual_max=cfg.residual_max,
                   margin=cfg.collision_margin, clearance=cfg.contact_clearance,
                   max_points=cfg.collision_points, links=cfg.collision_links)

    def align(self, contacts: np.ndarray, normals_out: np.ndarray, sample: int) -> Alignment:
        """Pose the hand of ``sample`` on ``contacts (3, 3)`` with outward ``normals_out (3, 3)``."""
        rs = self.reach_set
        palm2obj = fit_rigid(rs.pad_centres[sample], contacts, rs.pad_normals[sample],
                             -np.asarray(normals_out, dtype=float))
        joints = np.asarray(rs.joints[sample], dtype=float)
        near = np.linalg.norm(self.cloud[:, None, :] - contacts[None], axis=-1).min(axis=1)
        pts = self.cloud[near > self.clearance]
        if len(pts) == 0 or len(self.checked) == 0:
            return Alignment(palm2obj, joints, 0.0, -1)
        pts_palm = apply(invert(palm2obj), pts)
        frames = self.hand.fk(joints[None]).link_frames[0]
        sd = self.hand.signed_distance(pts_palm, frames)        # (n_links, n)
        depth = np.full(len(sd), -np.inf)
        depth[self.checked] = -sd[self.checked].min(axis=1)
        link = int(np.argmax(depth))
        pen = float(max(depth[link], 0.0))
        return Alignment(palm2obj, joints, pen, link if pen > self.margin else -1)

    def __call__(self, contacts: np.ndarray, normals_out: np.ndarray, q: float, r: float,
                 sample: int) -> tuple[str, Alignment | None]:
        """``(reason, alignment)``; reason '' when the hypothesis passes (REASONS)."""
        if not q > 0:
            return "no_force_closure", self._maybe_align(contacts, normals_out, sample)
        if not r <= self.residual_max:
            return "residual", self._maybe_align(contacts, normals_out, sample)
        al = self.align(contacts, normals_out, sample)
        return ("collision" if al.link >= 0 else ""), al

    def _maybe_align(self, contacts, normals_out, sample) -> Alignment | None:
        # A failed hypothesis is still recorded with its pose (cheap: no collision test).
        if sample < 0:
            return None
        rs = self.reach_set
        palm2obj = fit_rigid(rs.pad_centres[sample], contacts, rs.pad_normals[sample],
                             -np.asarray(normals_out, dtype=float))
        return Alignment(palm2obj, np.asarray(rs.joints[sample], dtype=float), 0.0, -1)


__all__ = ["FinalCheck", "Alignment", "REASONS"]
