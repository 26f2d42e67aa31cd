"""Configuration of ``fgs plan`` (the ``plan`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class PlanConfig:
    """Multilevel stochastic hill climbing (docs/CONVENTIONS.md §6, paper Alg. 1)."""

    method: str = param("multilevel", "search method", choices=("multilevel", "flat", "random"))
    runs: int = param(100, "independent runs, each with its own generator derived from (seed, run)", ge=1, le=100_000)
    maxiter: int = param(100, "stochastic hill-climbing steps per level (paper: 100)", ge=0, le=100_000)
    beta: float = param(0.4, "weight of the reachability residual in Theta = Q - beta R (paper: 0.4)", ge=0, le=1e6)
    q_signed: bool = param(True, "Theta uses the signed epsilon (negative: distance of the origin beyond the hull's most violated facet) so the climb has a slope outside force closure; false = the paper's Q = max(epsilon, 0)")
    temperature: float = param(0.01, "T of the acceptance probability 1/(1+exp((Theta-Theta')/T))", gt=0, le=1e6)
    residual_max: float = param(0.15, "final check (b): a hypothesis with R above this is rejected", gt=0)
    max_rounds: int = param(30, "rounds per run before the run is recorded as failed", ge=1, le=10_000)
    collision_margin: float = param(0.002, "final check (c): cloud points deeper than this inside a hand link (m) count as collision", ge=0)
    # non_fingertip by default: with pad_and_tip contacts it raised stable grasps (20 runs, r1) on the
    # bunny 60 -> 75 %, milk box 40 -> 90 %, waschmittel 40 -> 70 %, cup 25 -> 30 % (lead, 14:45 UTC).
    collision_links: str = param("non_fingertip", "final check (c) tests the palm and knuckles (palm), every link but the fingertips (non_fingertip), or nothing (none: skip check c)", choices=("palm", "non_fingertip", "none"))
    contact_clearance: float = param(0.02, "final check (c): cloud points closer than this to a contact (m) are ignored (the pads touch there)", ge=0)
    collision_points: int = param(6000, "final check (c): the cloud is thinned to at most this many points", ge=1, le=10_000_000)
    min_contact_distance: float = param(0.023, "contacts closer than this (m, one pad width) are inadmissible: two pads cannot touch there", ge=0)
    children_cap: int = param(512, "children combinations evaluated per level; larger products are sampled", ge=1, le=1_000_000)
