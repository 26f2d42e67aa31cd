"""Writing a scan as a plain cloud file that ``fgs extract`` reads like any other cloud."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgs.errors import InputError

CLOUD_SUFFIXES = (".npy", ".ply", ".xyz")


def write_cloud(path: str | Path, points: np.ndarray, normals: np.ndarray) -> Path:
    """Write ``points`` (n, 3) m and outward ``normals`` (n, 3) as .npy (n, 6), .ply or .xyz."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(f"{path}: cannot write a cloud as {suffix!r} "
                         f"(expected one of {', '.join(CLOUD_SUFFIXES)} or .h5 for a scan artifact)")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.hstack([points, normals]).astype(np.float64)
    tmp = path.with_name(f".{path.name}.tmp{suffix}")
    if suffix == ".npy":
        np.save(tmp, data)
    elif suffix == ".xyz":
        np.savetxt(tmp, data, fmt="%.7g")
    else:
        import open3d as o3d

        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(points)
        pcd.normals = o3d.utility.Vector3dVector(normals)
        if not o3d.io.write_point_cloud(str(tmp), pcd, write_ascii=False):
            raise InputError(f"{path}: open3d could not write the cloud")
    tmp.replace(path)  # atomic: a half-written cloud never appears under the final name
    return path
