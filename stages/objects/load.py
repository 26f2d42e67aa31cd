"""Loading an object file: a triangle mesh (obj/stl/ply) or a point cloud (ply/pcd/xyz/npy).

Returns an :class:`ObjectGeometry` in metres in the file's own frame (the object frame). A
``.ply`` with faces is a mesh, without faces a cloud. ``.xyz`` is text with 3 or 6 columns
(x y z [nx ny nz]); ``.npy`` holds an (n, 3) or (n, 6) array.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgs.errors import InputError

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".npy", ".txt")


@dataclass(frozen=True)
class ObjectGeometry:
    """An object as read from its file.

    vertices : (v, 3) float64, m, object frame (empty for a cloud)
    faces    : (f, 3) int64 (empty for a cloud)
    points   : (n, 3) float64, m, object frame (empty for a mesh: sample it instead)
    normals  : (n, 3) float64 unit, outward, or None when the file has none
    """

    vertices: np.ndarray
    faces: np.ndarray
    points: np.ndarray
    normals: np.ndarray | None

    @property
    def is_mesh(self) -> bool:
        return len(self.faces) > 0


def _check_finite(arr: np.ndarray, path: Path, what: str) -> None:
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{path}: {what} have shape {arr.shape}, expected (n, 3)")
    if len(arr) == 0:
        raise InputError(f"{path}: the file holds no {what} (expected a non-empty mesh or cloud)")
    bad = ~np.isfinite(arr).all(1)
    if bad.any():
        raise InputError(
            f"{path}: {int(bad.sum())} of {len(arr)} {what} are NaN or infinite "
            "(expected finite coordinates)"
        )


def _normals_or_none(n: np.ndarray | None) -> np.ndarray | None:
    if n is None or len(n) == 0:
        return None
    n = np.asarray(n, dtype=float)
    norm = np.linalg.norm(n, axis=1)
    if not np.isfinite(n).all() or (norm < 1e-9).any():
        return None  # unusable normals are re-estimated rather than trusted
    return n / norm[:, None]


def _cloud(points: np.ndarray, normals: np.ndarray | None, path: Path, scale: float) -> ObjectGeometry:
    pts = np.asarray(points, dtype=float) * scale
    _check_finite(pts, path, "points")
    return ObjectGeometry(np.zeros((0, 3)), np.zeros((0, 3), np.int64), pts, _normals_or_none(normals))


def load_object(path: str | Path, scale: float = 1.0) -> ObjectGeometry:
    """Read a mesh or cloud file; one-line :class:`InputError` for anything unusable."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist (expected a mesh or point-cloud file)")
    if path.is_dir():
        raise InputError(f"{path} is a directory (expected a mesh or point-cloud file)")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise InputError(f"{path}: not a readable .npy array ({exc})") from None
        if arr.ndim != 2 or arr.shape[1] not in (3, 6):
            raise InputError(f"{path}: array of shape {arr.shape}, expected (n, 3) or (n, 6)")
        return _cloud(arr[:, :3], arr[:, 3:6] if arr.shape[1] == 6 else None, path, scale)
    if suffix in (".xyz", ".txt"):
        if not path.read_text(errors="replace").strip():
            raise InputError(f"{path}: the file holds no points (expected a non-empty cloud)")
        try:
            arr = np.loadtxt(path, ndmin=2)
        except ValueError as exc:
            raise InputError(f"{path}: not a whitespace-separated table of numbers ({exc})") from None
        if arr.size == 0:
            raise InputError(f"{path}: the file holds no points (expected a non-empty cloud)")
        if arr.shape[1] not in (3, 6):
            raise InputError(f"{path}: {arr.shape[1]} columns, expected 3 (x y z) or 6 (with normals)")
        return _cloud(arr[:, :3], arr[:, 3:6] if arr.shape[1] == 6 else None, path, scale)
    if suffix == ".pcd":
        import open3d as o3d

        pcd = o3d.io.read_point_cloud(str(path))
        pts = np.asarray(pcd.points)
        return _cloud(pts, np.asarray(pcd.normals) if pcd.has_normals() else None, path, scale)
    if suffix not in MESH_SUFFIXES:
        raise InputError(
            f"{path}: unknown file type {suffix!r} (expected a mesh: obj/stl/ply, "
            "or a cloud: ply/pcd/xyz/npy)"
        )
    import trimesh

    try:
        geom = trimesh.load(path, force=None, process=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise InputError(f"{path}: cannot be read as a mesh or cloud ({exc.__class__.__name__})") from None
    if isinstance(geom, trimesh.Scene):
        geom = geom.dump(concatenate=True) if geom.geometry else None
    if isinstance(geom, trimesh.PointCloud):
        normals = geom.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
        nrm = None
        if normals is not None and {"nx", "ny", "nz"} <= set(normals.dtype.names or ()):
            nrm = np.stack([normals["nx"], normals["ny"], normals["nz"]], 1)
        return _cloud(np.asarray(geom.vertices), nrm, path, scale)
    if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
        pts = np.asarray(getattr(geom, "vertices", np.zeros((0, 3))))
        return _cloud(pts, None, path, scale)
    v = np.asarray(geom.vertices, dtype=float) * scale
    _check_finite(v, path, "vertices")
    f = np.asarray(geom.faces, dtype=np.int64)
    return ObjectGeometry(v, f, np.zeros((0, 3)), None)
