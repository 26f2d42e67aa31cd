"""Configuration of the virtual depth sensor (the ``sensor`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class SensorConfig:
    """A pinhole depth camera with noise along the viewing ray (Kinect-class defaults)."""

    width: int = param(640, "image width, pixels", ge=8)
    height: int = param(480, "image height, pixels", ge=8)
    fov_deg: float = param(57.0, "horizontal field of view, degrees", gt=1, lt=179)
    distance: float = param(0.7, "camera distance from the object centre, m", gt=0)
    noise_sigma: float = param(0.002, "std of Gaussian noise along each viewing ray, m", ge=0)
    views: int = param(8, "views placed around the object for a full (multi-view) scan", ge=1)
    elevation_deg: float = param(30.0, "camera elevation above the object's horizontal plane, degrees", ge=-89, le=89)
