"""Configuration of ``fgs plan`` (the ``plan`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class PlanConfig:
    """Multilevel stochastic hill climbing (SPEC.md §6, paper Alg. 1)."""

    method: str = param("multilevel", "search method", choices=("multilevel", "flat", "random"))
    runs: int = param(100, "independent runs, each with its own generator derived from (seed, run)", ge=1)
    maxiter: int = param(100, "stochastic hill-climbing steps per level (paper: 100)", ge=0)
    beta: float = param(0.4, "weight of the reachability residual in Theta = Q - beta R (paper: 0.4)", ge=0)
    temperature: float = param(0.01, "T of the acceptance probability 1/(1+exp((Theta-Theta')/T))", gt=0)
    residual_max: float = param(0.15, "final check (b): a hypothesis with R above this is rejected", gt=0)
    max_rounds: int = param(30, "rounds per run before the run is recorded as failed", ge=1)
    collision_margin: float = param(0.002, "final check (c): cloud points deeper than this inside a non-pad hand link (m) count as collision", ge=0)
