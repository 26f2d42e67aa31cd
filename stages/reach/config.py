"""Configuration of ``fgs reach`` (the ``reach`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class ReachConfig:
    """The sampled reachability manifold of the hand (docs/CONVENTIONS.md §4)."""

    hand: str = param("barrett_bh8_282",
                      "hand description: a name in data/hands/ or a path to a .yaml")
    samples: int = param(100_000, "number K of accepted postures to keep", ge=1, le=2_000_000)
    batch: int = param(8192, "postures drawn per rejection-sampling batch (small batches stay "
                       "in cache)", ge=1, le=1_000_000)
    length_scale: float = param(0.1, "L_h, m: divides pad distances in the 6-number code", gt=0)
    min_pad_distance: float = param(0.023, "pads closer than this (m, one pad width) are "
                                    "rejected", ge=0)
    facing_min_cos: float = param(
        0.0, "each pad normal must point into the pad triangle: min cosine to the direction "
        "towards the other pads' centroid", ge=-1, le=1)
    max_draws: int = param(50_000_000, "give up (NoResultError) after drawing this many postures",
                           ge=1, le=10_000_000_000)
    # pad_and_tip by default, against CONVENTIONS.md §4's pad centre: with pad-centre contacts the Barrett
    # reaches almost no grasp on objects under ~12 cm (docs/hand.md); bunny r1 plan success
    # 35 % -> 100 % in the lead's measurement.
    contact_region: str = param(
        "pad_and_tip", "where a finger touches: the pad centre (CONVENTIONS.md §4), anywhere along the pad "
        "face, or along the face and round the tip", choices=("pad_centre", "pad", "pad_and_tip"))
    # complete by default (our extension): the paper's 6 numbers lose the angles between the
    # normals and the contact triangle (docs/hand.md, "the code").
    code: str = param(
        "complete", "the contact code the manifold indexes: paper (6 numbers: pair distances and "
        "normal differences) or complete (12: the distances and each normal in the contact "
        "triangle's frame, rigid-invariant and complete)", choices=("paper", "complete"))
