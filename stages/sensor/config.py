"""Configuration of the virtual depth sensor (the ``sensor`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class SensorConfig:
    """A pinhole depth camera with Gaussian noise along the viewing ray (Kinect-class defaults).

    Views of a full scan sit on a circle around the object centre (the centre of its bounding
    box) at ``distance``, evenly spaced in azimuth, with the elevation alternating between
    ``+elevation_deg`` and ``-elevation_deg`` so that the top and the bottom are both seen.
    A single (partial) view sits at ``partial_azimuth_deg`` and ``+elevation_deg``.
    """

    width: int = param(640, "image width, pixels", ge=8, le=8192)
    height: int = param(480, "image height, pixels", ge=8, le=8192)
    fov_deg: float = param(57.0, "horizontal field of view, degrees", gt=1, lt=179)
    distance: float = param(0.7, "camera distance from the object centre, m", gt=0)
    noise_sigma: float = param(0.001, "std of Gaussian noise along each viewing ray, m (Kinect-class at ~0.7 m; the paper gives none)", ge=0)
    views: int = param(8, "views placed around the object for a full (multi-view) scan", ge=1, le=1000)
    elevation_deg: float = param(30.0, "camera elevation above the object's horizontal plane, degrees", ge=-89, le=89)
    up_axis: str = param("z", "object axis that the elevation is measured from", choices=("x", "y", "z"))
    partial_azimuth_deg: float = param(45.0, "azimuth of the single view of a partial scan, degrees (45: an oblique view that sees two sides of a box)")
    max_incidence_deg: float = param(80.0, "rays meeting the surface more obliquely than this return nothing (degrees from the normal)", gt=0, le=90)
    normals_k: int = param(24, "k nearest neighbours (of the same view) for PCA normal estimation", ge=3, le=1000)
