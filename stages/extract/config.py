"""Configuration of ``fgs extract`` (the ``extract`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class ExtractConfig:
    """How the object's cloud is sampled and which candidates become fingertip units."""

    fingertip: str = param("r1", "default fingertip size: a key of `fingertips` (r1, r2)")
    spacing_factor: float = param(0.5, "candidate spacing s = spacing_factor * r (paper: 1/2)", gt=0, le=2)
    min_points_per_disc: int = param(30, "mesh sampling density: points expected in a disc of the smallest fingertip size; fewer found around a candidate rejects it as 'sparse'", ge=3)
    planarity_max: float = param(0.08, "max std of signed point-to-disc distances over the disc, as a fraction of r", gt=0)
    normal_spread_max_deg: float = param(20.0, "max std of angles between neighbour normals and the candidate normal, degrees", gt=0, le=90)
    support: bool = param(True, "require the disc to be covered on all sides (our addition; see SPEC.md §2)")
    support_centroid_max: float = param(0.25, "max offset of the projected neighbourhood centroid from the candidate, fraction of r", gt=0, le=1)
    support_sectors: int = param(8, "angular sectors of the disc's outer ring that must each hold a point", ge=1, le=64)
    support_ring_inner: float = param(0.5, "inner radius of the outer ring, fraction of r", ge=0, lt=1)
    normals_k: int = param(20, "k nearest neighbours for normal estimation of clouds without normals", ge=3)
