"""The ``scan`` artifact: a virtual depth-sensor scan of a mesh (written by ``fgs eval scan``).

Layout (schema version 1), object frame, metres:

==========================  ============  =========  ===============================================
dataset                     shape         dtype      meaning
==========================  ============  =========  ===============================================
``/points``                 (n, 3)        float64    measured (noisy) points, m
``/normals``                (n, 3)        float64    unit normals, outward (towards the camera)
``/view``                   (n,)          int32      view (index into ``/cam2obj``) of each point
``/surface_points``         (n, 3)        float64    noise-free hit of the same ray on the mesh, m
``/triangles``              (n,)          int64      mesh triangle hit by the ray
``/cam2obj``                (v, 4, 4)     float64    camera poses; camera frame x right, y down,
                                                     z forward (OpenCV)
``/intrinsics``             (6,)          float64    width, height (px), fx, fy, cx, cy (px)
``/depth_jump``             (n,)          float64    how much nearer an image neighbour (2 px) is, m
                                                     (optional: absent in older files, read as 0)
``/pixel``                  (n,)          int64      pixel of the point in its view, v·width + u
                                                     (optional, as ``/depth_jump``)
==========================  ============  =========  ===============================================

Root attributes beyond the common provenance: ``noise_sigma`` (float, m, std of the noise along
each viewing ray), ``rays_cast`` (int), ``normals_source`` = ``"pca-towards-camera"``.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from fgs.artifacts.core import Provenance, open_artifact, read_array, write_array, write_artifact
from fgs.sensor.camera import Intrinsics
from fgs.sensor.core import Scan

KIND = "scan"
SCHEMA_VERSION = 1
NORMALS_SOURCE = "pca-towards-camera"


def write(path: str | Path, record: Scan, provenance: Provenance) -> Path:
    def fill(f: h5py.File) -> None:
        f.attrs["noise_sigma"] = float(record.noise_sigma)
        f.attrs["rays_cast"] = int(record.rays_cast)
        f.attrs["normals_source"] = NORMALS_SOURCE
        write_array(f, "points", record.points, unit="m", frame="object")
        write_array(f, "normals", record.normals, frame="object", doc="outward unit normals")
        write_array(f, "view", record.view.astype(np.int32))
        write_array(f, "surface_points", record.surface_points, unit="m", frame="object")
        write_array(f, "triangles", record.triangles.astype(np.int64))
        write_array(f, "cam2obj", record.cam2obj, unit="m", doc="camera (OpenCV) to object")
        write_array(f, "intrinsics", record.intrinsics.as_array(),
                    doc="width, height, fx, fy, cx, cy (pixels)")
        write_array(f, "depth_jump", record.depth_jump, unit="m",
                    doc="nearer image neighbour within 2 px, by this much")
        write_array(f, "pixel", record.pixel.astype(np.int64), doc="v * width + u")

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def read(path: str | Path) -> tuple[Scan, Provenance]:
    with open_artifact(path, KIND, (SCHEMA_VERSION,)) as (f, prov):
        record = Scan(
            points=read_array(f, "points", float),
            normals=read_array(f, "normals", float),
            view=read_array(f, "view", np.int32),
            surface_points=read_array(f, "surface_points", float),
            triangles=read_array(f, "triangles", np.int64),
            cam2obj=read_array(f, "cam2obj", float),
            intrinsics=Intrinsics.from_array(read_array(f, "intrinsics", float)),
            noise_sigma=float(f.attrs["noise_sigma"]),
            rays_cast=int(f.attrs["rays_cast"]),
            depth_jump=(read_array(f, "depth_jump", float) if "depth_jump" in f
                        else np.zeros(f["points"].shape[0])),
            pixel=(read_array(f, "pixel", np.int64) if "pixel" in f
                   else np.zeros(f["points"].shape[0], np.int64)),
        )
    return record, prov


def summary(path: str | Path) -> dict:
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        n = f["points"].shape[0]
        views = f["cam2obj"].shape[0]
        intr = f["intrinsics"][()]
        return {"points": int(n), "views": int(views), "noise_sigma_m": float(f.attrs["noise_sigma"]),
                "image": f"{int(intr[0])}x{int(intr[1])}", "rays_cast": int(f.attrs["rays_cast"])}
