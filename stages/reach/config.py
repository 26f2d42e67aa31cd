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
    # paper by default: with the kinematic fit as the final check the two codes are as stable,
    # and the paper's takes fewer rounds (the report's ablation, 30 runs, r1, mean over the three
    # objects: 99 % either way, 2.06 against 2.68 rounds); the complete code stays an option
    # (docs/hand.md). Its residual does choose the search's starts (plan.start_reach).
    code: str = param(
        "paper", "the contact code the manifold indexes: paper (6 numbers: pair distances and "
        "normal differences) or complete (12: the distances and each normal in the contact "
        "triangle's frame, rigid-invariant and complete)", choices=("paper", "complete"))
    # 3 x 1000: spoon r1 0 -> 100 % stable in 20 runs (with the touch rule's back faces left out);
    # the tip pinches of thin parts are a sliver of joint space uniform draws rarely hit
    pinch_rounds: int = param(
        3, "rounds of tip-pinch samples fitted to generated slabs 1-12 mm thick and appended to "
        "the drawn set (fgs.reach.pinch; 0 = none)", ge=0, le=20)
    pinch_targets: int = param(1000, "generated slab contact sets per pinch round", ge=0,
                               le=1_000_000)
