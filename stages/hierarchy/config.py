"""Configuration of ``fgs hierarchy`` (the ``hierarchy`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class HierarchyConfig:
    """The agglomerative hierarchy over fingertip units (docs/CONVENTIONS.md §3)."""

    levels: int = param(4, "number of levels l; level 0 holds every unit (paper: 4)", ge=1, le=12)
    top_size: int = param(20, "number of cells on the top level l-1 (paper: 20)", ge=1, le=1_000_000)
    alpha: float = param(1.0, "weight of the normal term in the unit distance (CONVENTIONS.md §3)", ge=0, le=1e6)
    linkage: str = param("ward", "scipy linkage method", choices=("ward", "average", "complete", "single"))
