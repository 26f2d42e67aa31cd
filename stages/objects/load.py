"""Loading an object file: a triangle mesh (obj/stl/ply) or a point cloud (ply/pcd/xyz/npy).

Returns an :class:`ObjectGeometry` in metres in the file's own frame (the object frame). A
``.ply`` (ASCII or binary) with faces is a mesh, without faces a cloud. ``.xyz`` is text with 3
or 6 columns (x y z [nx ny nz]); ``.npy`` holds an (n, 3) or (n, 6) numeric array.

This is the one validation layer for objects: everything returned has been checked, and
everything refused raises a one-line :class:`InputError`. Limits (refused beyond):

* a regular file (no FIFO, device or directory) of at most ``MAX_FILE_BYTES``;
* at most ``MAX_POINTS`` points or vertices and ``MAX_FACES`` faces;
* finite coordinates within ``MAX_COORD`` m of the origin after scaling, not all equal;
* face indices naming existing vertices (an OBJ index 0 or beyond the vertex count is refused).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgs.errors import InputError

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".npy", ".txt")

MAX_FILE_BYTES = 2 << 30
MAX_POINTS = 20_000_000
MAX_FACES = 20_000_000
#: m: an object is expected within a kilometre of its frame's origin (1e300 would overflow later).
MAX_COORD = 1e3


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
    if len(arr) > MAX_POINTS:
        raise InputError(f"{path}: {len(arr)} {what}, more than the limit of {MAX_POINTS}")
    bad = ~np.isfinite(arr).all(1)
    if bad.any():
        raise InputError(
            f"{path}: {int(bad.sum())} of {len(arr)} {what} are NaN or infinite "
            "(expected finite coordinates)"
        )
    far = float(np.abs(arr).max())
    if far > MAX_COORD:
        raise InputError(f"{path}: {what} reach {far:.3g} m from the origin, beyond {MAX_COORD:g} m "
                         "(is the scale right? coordinates are taken in metres)")
    if not (arr.max(0) - arr.min(0)).any():
        raise InputError(f"{path}: all {len(arr)} {what} coincide (expected an object with extent)")


def _check_faces(faces: np.ndarray, n_vertices: int, path: Path) -> None:
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{path}: faces have shape {faces.shape}, expected (f, 3) triangles")
    if len(faces) > MAX_FACES:
        raise InputError(f"{path}: {len(faces)} faces, more than the limit of {MAX_FACES}")
    if len(faces) and (faces.min() < 0 or faces.max() >= n_vertices):
        raise InputError(f"{path}: face indices span {faces.min()}..{faces.max()}, expected "
                         f"0..{n_vertices - 1} (the file's {n_vertices} vertices)")


def _check_obj_indices(path: Path) -> None:
    """OBJ indices are 1-based (negative = relative); trimesh silently clamps a 0 or overflow."""
    n_vertices = 0
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, 1):
            line = raw.split(b"#", 1)[0].split()
            if not line:
                continue
            if line[0] == b"v":
                n_vertices += 1
            elif line[0] == b"f":
                for token in line[1:]:
                    try:
                        idx = int(token.split(b"/", 1)[0])
                    except ValueError:
                        raise InputError(f"{path}: line {number}: face index {token[:20]!r} is "
                                         "not an integer") from None
                    if idx == 0 or abs(idx) > n_vertices:
                        raise InputError(
                            f"{path}: line {number}: face index {idx} names no vertex "
                            f"(expected 1..{n_vertices} or -{n_vertices}..-1; OBJ counts from 1)")


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path} does not exist (expected a mesh or point-cloud file)")
    if path.is_dir():
        raise InputError(f"{path} is a directory (expected a mesh or point-cloud file)")
    if not path.is_file():
        raise InputError(f"{path} is not a regular file (a FIFO or device? expected a mesh or "
                         "point-cloud file)")
    size = path.stat().st_size
    if size == 0:
        raise InputError(f"{path} is empty: it holds no points (expected a mesh or point-cloud file)")
    if size > MAX_FILE_BYTES:
        raise InputError(f"{path}: {size} bytes, more than the limit of {MAX_FILE_BYTES}")
    try:
        with open(path, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise InputError(f"{path} cannot be read ({exc.strerror})") from None


def _load_npy(path: Path) -> np.ndarray:
    # Memory-map first: the header alone says dtype and shape, so a header claiming 10^11 rows
    # or a structured/string array is refused before anything is allocated.
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - numpy parses the header with ast: any error type

        why = " ".join(str(exc).split())[:80]
        raise InputError(f"{path}: not a readable .npy array ({why})") from None
    if not isinstance(arr, np.ndarray):
        getattr(arr, "close", lambda: None)()
        raise InputError(f"{path}: not a single .npy array (an .npz archive renamed?)")
    if arr.dtype.names is not None or arr.dtype.kind not in "fiu":
        raise InputError(f"{path}: array of dtype {arr.dtype}, expected real numbers")
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise InputError(f"{path}: array of shape {arr.shape}, expected (n, 3) or (n, 6)")
    if arr.shape[0] > MAX_POINTS:
        raise InputError(f"{path}: {arr.shape[0]} points, more than the limit of {MAX_POINTS}")
    return np.array(arr, dtype=float)


def _ply_normals(geom: object) -> np.ndarray | None:
    """Normals of a PLY cloud read by trimesh: binary gives a record array, ASCII a dict."""
    data = getattr(geom, "metadata", {}).get("_ply_raw", {}).get("vertex", {}).get("data")
    if data is None:
        return None
    names = set(data) if isinstance(data, dict) else set(getattr(data.dtype, "names", None) or ())
    if not {"nx", "ny", "nz"} <= names:
        return None
    try:
        return np.stack([np.asarray(data[k], dtype=float).ravel() for k in ("nx", "ny", "nz")], 1)
    except (TypeError, ValueError):
        return None


def _normals_or_none(n: np.ndarray | None) -> np.ndarray | None:
    if n is None or len(n) == 0:
        return None
    n = np.asarray(n, dtype=float)
    if not np.isfinite(n).all():
        return None  # unusable normals are re-estimated rather than trusted
    # Scale each row by its largest entry first: squaring 1e154 overflows.
    n = n / np.maximum(np.abs(n).max(1, keepdims=True), 1e-300)
    norm = np.linalg.norm(n, axis=1)
    if not (norm > 1e-9).all():
        return None
    return n / norm[:, None]


def _cloud(points: np.ndarray, normals: np.ndarray | None, path: Path, scale: float) -> ObjectGeometry:
    with np.errstate(over="ignore", invalid="ignore"):
        pts = np.asarray(points, dtype=float) * scale
    _check_finite(pts, path, "points")
    if normals is not None and np.shape(normals) != pts.shape:
        normals = None
    return ObjectGeometry(np.zeros((0, 3)), np.zeros((0, 3), np.int64), pts, _normals_or_none(normals))


def load_object(path: str | Path, scale: float = 1.0) -> ObjectGeometry:
    """Read a mesh or cloud file; one-line :class:`InputError` for anything unusable."""
    path = Path(path)
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"{path}: scale {scale} must be a finite number > 0")
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        arr = _load_npy(path)
        return _cloud(arr[:, :3], arr[:, 3:6] if arr.shape[1] == 6 else None, path, scale)
    if suffix in (".xyz", ".txt"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "input contains no data": refused just below
                arr = np.loadtxt(path, ndmin=2, dtype=float)
        except (ValueError, UnicodeDecodeError) as exc:
            why = " ".join(str(exc).split())[:80]
            raise InputError(f"{path}: not a whitespace-separated table of numbers ({why})") from None
        if arr.size == 0:
            raise InputError(f"{path}: the file holds no points (expected a non-empty cloud)")
        if arr.shape[1] not in (3, 6):
            raise InputError(f"{path}: {arr.shape[1]} columns, expected 3 (x y z) or 6 (with normals)")
        return _cloud(arr[:, :3], arr[:, 3:6] if arr.shape[1] == 6 else None, path, scale)
    if suffix == ".pcd":
        import open3d as o3d

        pcd = o3d.io.read_point_cloud(str(path), format="pcd")
        pts = np.asarray(pcd.points)
        if len(pts) == 0:
            raise InputError(f"{path}: no points could be read (expected a PCD point cloud)")
        return _cloud(pts, np.asarray(pcd.normals) if pcd.has_normals() else None, path, scale)
    if suffix not in MESH_SUFFIXES:
        raise InputError(
            f"{path}: unknown file type {suffix!r} (expected a mesh: obj/stl/ply, "
            "or a cloud: ply/pcd/xyz/npy)"
        )
    if suffix == ".obj":
        _check_obj_indices(path)
    import trimesh

    try:
        # Unprocessed, so that NaN vertices and bad face indices are seen (processing drops or
        # clamps them); processed below once they passed.
        geom = trimesh.load(path, force=None, process=False)
        if isinstance(geom, trimesh.Scene):
            geom = geom.dump(concatenate=True) if geom.geometry else None
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for malformed files
        raise InputError(f"{path}: cannot be read as a mesh or cloud ({exc.__class__.__name__})") from None
    if isinstance(geom, trimesh.PointCloud):
        return _cloud(np.asarray(geom.vertices), _ply_normals(geom), path, scale)
    if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
        pts = np.asarray(getattr(geom, "vertices", np.zeros((0, 3))))
        return _cloud(pts, None, path, scale)
    with np.errstate(over="ignore", invalid="ignore"):
        v = np.asarray(geom.vertices, dtype=float) * scale
    _check_finite(v, path, "vertices")
    f = np.asarray(geom.faces, dtype=np.int64)
    _check_faces(f, len(v), path)
    mesh = trimesh.Trimesh(v, f, process=True)
    return ObjectGeometry(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, np.int64),
                          np.zeros((0, 3)), None)
