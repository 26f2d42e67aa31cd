"""Configuration of ``fgs extract`` (the ``extract`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class ExtractConfig:
    """How the object's cloud is sampled and which candidates become fingertip units."""

    fingertip: str = param("r1", "default fingertip size: a key of `fingertips` (r1, r2)")
    spacing_factor: float = param(0.5, "candidate spacing s = spacing_factor * r (paper: 1/2)", gt=0, le=2)
    sample_points_per_disc: float = param(80.0, "mesh sampling density: points expected in a flat disc of the smallest fingertip size (Poisson-disk sampling)", ge=3, le=10_000)
    min_points_per_disc: int = param(30, "fewer front-facing cloud points within r of a candidate reject it as 'sparse'", ge=3, le=1_000_000)
    facing_min_cos: float = param(0.5, "a cloud point within r belongs to the disc's neighbourhood only if n_j . n_i exceeds this (drops the far side of thin parts and faces across sharp edges)", ge=-1, lt=1)
    planarity_max: float = param(0.08, "max std of signed point-to-disc distances over the disc, as a fraction of r", gt=0)
    normal_spread_max_deg: float = param(20.0, "max RMS angle between neighbour normals and the unit normal, degrees", gt=0, le=90)
    support: bool = param(True, "require the disc to be covered on all sides (our addition; see CONVENTIONS.md §2)")
    support_centroid_max: float = param(0.2, "max offset of the projected neighbourhood centroid from the candidate, fraction of r", gt=0, le=1)
    support_sectors: int = param(6, "the outer ring must hold points in every direction: its largest angular gap may not exceed 360 deg / support_sectors", ge=1, le=64)
    support_ring_inner: float = param(0.6, "inner radius of the outer ring, fraction of r", ge=0, lt=1)
    strip: bool = param(True, "strip support: on a part narrower than the disc (a spoon handle) accept a candidate whose pad rests on a strip of surface running the disc's length")
    strip_band: float = param(0.1, "strip support: points no lower than this below the disc plane carry the pad, fraction of r", gt=0, le=1)
    strip_narrow: float = param(0.75, "strip support applies only where the facing surface ends on both sides of the strip within this, fraction of r", gt=0, le=1)
    strip_min_halfwidth: float = param(0.25, "strip support: the carrying strip reaches at least this far on each side of the candidate, fraction of r", gt=0, le=1)
    strip_ridge: str = param("fallback", "strip support also on a convex ridge wider than the disc (a round handle: the facing surface falls below strip_band on both sides of the strip and nowhere rises above it; the pad touches along the ridge): always, never, or fallback = only when the units found without it hold no force-closure triple (spaces of up to 64 units are enumerated; docs/extract.md)", choices=("never", "fallback", "always"))
    ridge_reserve: bool = param(True, "strip_ridge fallback: a space of at most 64 units that does hold a force-closure triple keeps the convex-ridge units it would gain in reserve (fingertips.h5 reserve/); fgs hierarchy also builds the hierarchy with them, and fgs plan searches that one when no triple of the units alone passes its final check (docs/extract.md, 'The reserve')")
    strip_ridge_min_radius: float = param(1.0, "strip_ridge: the ridge's carrying strip is at least as wide as a ridge of this curvature radius gives it, fraction of r (1: the pad's own radius; keeps rounded box edges out)", gt=0, le=100)
    strip_min_points: int = param(12, "strip support: fewest carrying points", ge=3, le=100_000)
    border_grazing_deg: float = param(70.0, "scan border: a point whose normal is more than this off the ray to its camera (the surface turns away unseen), degrees", gt=0, le=90)
    border_depth_jump: float = param(0.01, "scan border: a pixel whose image neighbour (2 px) is nearer by more than this lies in the shadow of a nearer surface, m", gt=0, le=100)
    border_normal_fit: bool = param(True, "a unit whose disc holds a scan-border point carries the normal of the quadric fitted to its disc at the unit, not the disc's mean normal (which leans towards the camera there); no effect on complete clouds")
    unit_on_fit: bool = param(True, "place each unit on the quadric fitted to its disc neighbourhood instead of on its own, possibly noisy, cloud point")
    depth_smooth: int = param(1, "a depth image is averaged over the pixels within this many (a square of 2k+1) whose depth lies within depth_smooth_tol of the pixel's before it is back-projected: a 16-bit PNG holds whole millimetres, and on those steps the bunny's one view kept 14 closing unit triples of the float scan's 256 and planned nothing (3x3: 10 of 10 stable; docs/eval.md); 0 = raw", ge=0, le=10)
    depth_smooth_tol: float = param(0.003, "depth smoothing: neighbours farther in depth than this (m) are a step, not averaged in", gt=0, le=1)
    normals_k: int = param(20, "k nearest neighbours for normal estimation of clouds without normals", ge=3, le=1000)
    max_cloud_points: int = param(2_000_000, "refuse to sample a mesh into more points than this", ge=1000, le=50_000_000)
