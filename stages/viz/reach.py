"""Rerun logging of a reachability manifold: the pad centres of all samples as a cloud (one
colour per finger) and a handful of sampled hands, palm frame (``fgs reach --record``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from fgs.hand.model import HandModel
from fgs.reach.core import ReachSet
from fgs.viz.hand import log_hand

FINGER_COLOURS = np.array([(230, 80, 60), (60, 160, 230), (90, 200, 90)], dtype=np.uint8)
#: At most this many pad centres per finger go into the recording (keeps it small).
MAX_POINTS = 50_000


def log_reach(rec: Any, hand: HandModel, reach: ReachSet, n_hands: int = 6,
              seed: int = 0) -> None:
    """Log ``reach`` under ``reach/``: ``reach/pads/<finger>`` clouds, ``reach/hands/<i>``."""
    import rerun as rr

    rng = np.random.default_rng(seed)
    k = reach.n_samples
    pick = rng.choice(k, size=min(k, MAX_POINTS), replace=False) if k > MAX_POINTS else None
    rec.log("reach", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for f, finger in enumerate(hand.fingers):
        pts = reach.pad_centres[:, f] if pick is None else reach.pad_centres[pick, f]
        rec.log(f"reach/pads/{finger.name}", rr.Points3D(pts, radii=0.0008,
                                                          colors=FINGER_COLOURS[f]), static=True)
    chosen = rng.choice(k, size=min(n_hands, k), replace=False)
    frames = hand.fk(reach.joints[chosen]).link_frames
    for i, idx in enumerate(chosen):
        rec.set_time("sample", sequence=i)
        log_hand(rec, "reach/hand", hand, frames[i])
        rec.log("reach/hand/info", rr.TextDocument(
            f"sample {int(idx)}: joints (deg) {np.degrees(reach.joints[idx]).round(1).tolist()}"))
