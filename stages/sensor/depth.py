"""Depth images: back-projection to a cloud, depth jumps, and the image / intrinsics files.

A depth image is ``(h, w)`` float64 in metres, NaN where the sensor returned nothing; pixel
(u, v) is column u, row v, its centre at (u + 0.5, v + 0.5) as in :mod:`fgs.sensor.camera`.
Depth is z along the optical axis (the open3d / ROS convention), not the range along the ray.

Files (``fgs extract depth.png --intrinsics camera.json [--extrinsics pose.json]``):

* depth: a 16-bit PNG in millimetres (0 = no return), or a float32/float64 ``.npy`` (h, w) in
  metres (0 or NaN = no return);
* intrinsics: JSON with ``width``, ``height``, ``fx``, ``fy``, ``cx``, ``cy`` (pixels), or
  open3d's ``PinholeCameraIntrinsic`` JSON (``intrinsic_matrix`` column-major, ``width``,
  ``height``), or a ROS ``CameraInfo`` as JSON (``K`` / ``k`` row-major 3×3, ``width``,
  ``height``);
* extrinsics (optional): JSON ``{"cam2obj": 4×4}`` (row-major nested lists, OpenCV camera
  frame), or a bare 4×4 list; default identity (the cloud is then in the camera frame).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fgs.errors import InputError
from fgs.sensor.camera import Intrinsics

#: image neighbourhood (pixels, Chebyshev) searched for a nearer surface
JUMP_PIXELS = 2


def depth_jumps(depth: np.ndarray, k: int = JUMP_PIXELS) -> np.ndarray:
    """(h, w) m: how much nearer the nearest valid pixel within ``k`` px is (0 if none is nearer).

    A large value marks the shadowed side of a depth discontinuity: the surface there goes on
    behind a nearer one. NaN pixels (no return) neither count nor get a value (0).
    """
    d = np.asarray(depth, float)
    h, w = d.shape
    pad = np.full((h + 2 * k, w + 2 * k), np.inf)
    pad[k:k + h, k:k + w] = np.where(np.isfinite(d), d, np.inf)
    nearest = np.full((h, w), np.inf)
    for dv in range(-k, k + 1):
        for du in range(-k, k + 1):
            nearest = np.minimum(nearest, pad[k + dv:k + dv + h, k + du:k + du + w])
    jump = np.where(np.isfinite(d), d - nearest, 0.0)
    return np.maximum(np.nan_to_num(jump, nan=0.0, posinf=0.0, neginf=0.0), 0.0)


def back_project(depth: np.ndarray, intr: Intrinsics, cam2obj: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 3) m in the object frame, pixel index (n,) into ``depth.ravel()``).

    Only valid pixels (finite, > 0) give points.
    """
    d = np.asarray(depth, float)
    v, u = np.nonzero(np.isfinite(d) & (d > 0))
    z = d[v, u]
    pc = np.stack([(u + 0.5 - intr.cx) / intr.fx * z, (v + 0.5 - intr.cy) / intr.fy * z, z], 1)
    pose = np.eye(4) if cam2obj is None else np.asarray(cam2obj, float)
    return pc @ pose[:3, :3].T + pose[:3, 3], v * d.shape[1] + u


# --- files ------------------------------------------------------------------------------------

DEPTH_SUFFIXES = (".png", ".npy")


def is_depth_image(path: str | Path) -> bool:
    return Path(path).suffix.lower() in DEPTH_SUFFIXES


def read_depth(path: str | Path) -> np.ndarray:
    """(h, w) float64 m, NaN where there is no return. One-line InputError for a bad file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such depth image")
    if path.suffix.lower() == ".png":
        from PIL import Image

        try:
            with Image.open(path) as im:
                mode = im.mode
                raw = np.asarray(im)
        except OSError as exc:
            raise InputError(f"{path}: not a readable PNG ({exc})") from None
        if raw.ndim != 2 or raw.dtype not in (np.uint16, np.int32, np.uint8) or mode not in (
                "I;16", "I;16B", "I;16L", "I"):
            raise InputError(f"{path}: a depth PNG must be a single-channel 16-bit image in mm "
                             f"(got mode {mode}, shape {raw.shape})")
        depth = raw.astype(float) * 1e-3
    else:
        try:
            raw = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable .npy ({exc})") from None
        if raw.ndim != 2 or raw.dtype.kind != "f":
            raise InputError(f"{path}: a depth .npy must be a float (h, w) array in m "
                             f"(got {raw.dtype} {raw.shape})")
        depth = raw.astype(float)
    depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
    if not np.isfinite(depth).any():
        raise InputError(f"{path}: the depth image has no valid pixel (all zero or NaN)")
    return depth


def _json(path: str | Path, what: str) -> object:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what} file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: {what} is not valid JSON ({exc})") from None


def read_intrinsics(path: str | Path) -> Intrinsics:
    """Pinhole intrinsics from JSON (plain, open3d or ROS CameraInfo keys; see module doc)."""
    data = _json(path, "intrinsics")
    if not isinstance(data, dict):
        raise InputError(f"{path}: intrinsics must be a JSON object")
    try:
        width, height = int(data["width"]), int(data["height"])
        if "intrinsic_matrix" in data:  # open3d: column-major 3x3
            k = np.asarray(data["intrinsic_matrix"], float).reshape(3, 3).T
            fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        elif "K" in data or "k" in data:  # ROS CameraInfo: row-major 3x3
            k = np.asarray(data.get("K", data.get("k")), float).reshape(3, 3)
            fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        else:
            fx, fy, cx, cy = (float(data[key]) for key in ("fx", "fy", "cx", "cy"))
    except KeyError as exc:
        raise InputError(f"{path}: intrinsics lack {exc.args[0]!r} (expected width, height, "
                         "fx, fy, cx, cy)") from None
    except (TypeError, ValueError):
        raise InputError(f"{path}: intrinsics values must be numbers (a 3x3 K for "
                         "intrinsic_matrix / K)") from None
    if not (width > 0 and height > 0 and fx > 0 and fy > 0):
        raise InputError(f"{path}: intrinsics need width, height, fx, fy > 0")
    return Intrinsics(width, height, float(fx), float(fy), float(cx), float(cy))


def read_extrinsics(path: str | Path) -> np.ndarray:
    """cam2obj (4, 4) from JSON ``{"cam2obj": 4x4}`` or a bare 4x4 list."""
    data = _json(path, "extrinsics")
    if isinstance(data, dict):
        data = data.get("cam2obj")
    try:
        pose = np.asarray(data, float)
    except (TypeError, ValueError):
        pose = np.zeros(0)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InputError(f"{path}: extrinsics must be a 4x4 cam2obj matrix (JSON key cam2obj)")
    return pose


def write_depth_png(path: str | Path, depth: np.ndarray) -> Path:
    """Write (h, w) m as a 16-bit PNG in mm (NaN -> 0), atomically."""
    from PIL import Image

    path = Path(path)
    mm = np.round(np.nan_to_num(np.asarray(depth, float), nan=0.0) * 1e3)
    if (mm > 65535).any():
        raise InputError(f"{path}: depth beyond 65.535 m cannot be stored in a 16-bit PNG")
    tmp = path.with_name(f".{path.name}.tmp.png")
    Image.fromarray(mm.astype(np.uint16)).save(tmp)
    tmp.replace(path)
    return path


def write_json(path: str | Path, data: dict) -> Path:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
    return path


def intrinsics_json(intr: Intrinsics) -> dict:
    return {"width": intr.width, "height": intr.height, "fx": intr.fx, "fy": intr.fy,
            "cx": intr.cx, "cy": intr.cy}


def write_depth_images(path: str | Path, record) -> list[Path]:
    """Write a :class:`fgs.sensor.core.Scan` as depth images ``fgs extract`` reads.

    One view: ``NAME.png``; several: ``NAME-0.png``, ``NAME-1.png``, ... Each with its pose
    ``NAME[-i].pose.json`` (cam2obj), and the shared ``NAME.intrinsics.json``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stem = path.with_suffix("")
    intr = write_json(stem.with_name(stem.name + ".intrinsics.json"),
                      intrinsics_json(record.intrinsics))
    out = [intr]
    for v in range(record.n_views):
        base = stem if record.n_views == 1 else stem.with_name(f"{stem.name}-{v}")
        out.append(write_depth_png(base.with_suffix(".png"), record.depth_image(v)))
        out.append(write_json(base.with_name(base.name + ".pose.json"),
                              {"cam2obj": record.cam2obj[v].tolist()}))
    return out
