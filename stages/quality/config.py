"""Configuration of the grasp quality Q (the ``quality`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class QualityConfig:
    """Ferrari-Canny L1 quality over linearised Coulomb cones (docs/CONVENTIONS.md §5)."""

    friction: float = param(0.5, "Coulomb friction coefficient mu", gt=0, le=100)
    cone_edges: int = param(8, "edges k of each linearised friction cone", ge=3, le=64)
