"""What every fgs artifact shares: provenance, atomic writes, kind/version/freshness checks.

Every fgs artifact is an HDF5 file whose root group carries these attributes:

=================  ==========================================================================
``fgs_kind``       str, what the file holds: ``fingertips``, ``hierarchy``, ``reach``, ``plans``,
                   ``grasps``, ``scan``, ``eval``
``schema_version`` int, version of that kind's layout (see the kind's module in fgs.artifacts)
``stage``          str, the stage that wrote it (``extract``, ``hierarchy``, ...)
``fgs_version``    str, package version of the writer
``created``        str, UTC ISO-8601 time of writing
``seed``           int, the root seed (``-1`` where the stage uses no randomness)
``config``         str, JSON of the configuration sections the stage used
``inputs``         str, JSON list of ``{"role", "path", "sha256"}``: every file the stage read
``object``         str, JSON ``{"name", "path", "sha256", "scale"}`` of the object (``{}`` if none)
=================  ==========================================================================

Writes go to a temporary file in the destination directory and are renamed into place only after
the file is closed, so an interrupted run never leaves a file that looks valid. Readers check the
kind and schema version, and that every recorded input that still exists at its recorded path has
the recorded hash: an artifact built from an input that has since changed is *stale* and refused.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fgs.errors import INTERRUPTED, ArtifactError, FgsError, InputError
from fgs.provenance import InputRef, Provenance, file_sha256

# Re-exported: provenance lives in the h5py-free fgs.provenance; artifacts store it.
__all__ = ["InputRef", "Provenance", "file_sha256", "write_artifact", "write_atomic",
           "open_artifact", "peek_kind", "read_array", "read_strings", "write_array", "attr_str",
           "require", "require_attrs", "corrupt_guard", "stale_inputs"]

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def write_artifact(
    path: str | Path,
    kind: str,
    schema_version: int,
    provenance: Provenance,
    fill: Callable[[h5py.File], None],
) -> Path:
    """Write an artifact atomically: ``fill(h5file)`` writes the datasets.

    The file appears at ``path`` only once complete; on any exception nothing is left behind.
    """
    path = Path(path)
    if path.exists() and path.is_dir():
        raise InputError(f"output {path} is a directory (expected a file path ending in .h5)")

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["fgs_kind"] = kind
            f.attrs["schema_version"] = int(schema_version)
            for k, v in provenance.to_attrs().items():
                f.attrs[k] = v
            fill(f)

    return write_atomic(path, write)


def write_atomic(path: str | Path, write: Callable[[str], None]) -> Path:
    """Create ``path`` atomically: ``write(tmp)`` fills a temporary file next to it, which is
    renamed into place once complete; on any exception nothing is left behind."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"output {path} cannot be written ({exc.strerror})") from None
    os.close(fd)
    try:
        write(tmp)
        # mkstemp creates 0600; an artifact is an ordinary file, readable as the umask allows.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        if INTERRUPTED.is_set():
            raise KeyboardInterrupt  # a swallowed Ctrl-C / SIGTERM: do not publish the file
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


#: What h5py and numpy raise on a damaged file (flipped bytes, soft-link loops, wrong types).
CORRUPT = (OSError, KeyError, ValueError, TypeError, IndexError, AttributeError, RuntimeError,
           RecursionError, OverflowError, UnicodeDecodeError)


@contextlib.contextmanager
def corrupt_guard(path: str | Path) -> Iterator[None]:
    """Turn anything a damaged artifact makes h5py or numpy raise into one ArtifactError line."""
    try:
        yield
    except FgsError as exc:
        text = str(exc)
        raise type(exc)(text if str(path) in text else f"{path}: {text}") from None
    except CORRUPT as exc:
        why = " ".join(str(exc).split())[:100]
        raise ArtifactError(f"{path} is corrupt or not what its kind promises "
                            f"({exc.__class__.__name__}: {why})") from None


def _schema_version(value: Any, path: Path) -> int:
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ArtifactError(f"{path}: schema_version is {str(value)[:30]!r}, expected an integer")
    return int(value)


def peek_kind(path: str | Path) -> tuple[str, int]:
    """``(kind, schema_version)`` of an fgs artifact, with one-line errors for non-artifacts."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist (expected an fgs artifact .h5 file)")
    if path.is_dir():
        raise InputError(f"{path} is a directory (expected an fgs artifact .h5 file)")
    if not path.is_file():
        raise InputError(f"{path} is not a regular file (expected an fgs artifact .h5 file)")
    try:
        with open(path, "rb") as fh:
            signature = fh.read(8)
    except OSError as exc:
        raise InputError(f"{path} cannot be read ({exc.strerror})") from None
    if signature != HDF5_SIGNATURE:
        raise ArtifactError(f"{path} is not an HDF5 file (expected an fgs artifact)")
    with corrupt_guard(path):
        try:
            with h5py.File(path, "r") as f:
                kind = f.attrs.get("fgs_kind")
                version = f.attrs.get("schema_version")
        except OSError as exc:
            raise ArtifactError(f"cannot be read as HDF5 ({exc.__class__.__name__})") from None
    if kind is None or version is None:
        raise ArtifactError(f"{path} is an HDF5 file but not an fgs artifact (no fgs_kind)")
    if isinstance(kind, bytes):
        kind = kind.decode(errors="replace")
    if not isinstance(kind, str):
        raise ArtifactError(f"{path}: fgs_kind is not text")
    return kind, _schema_version(version, path)


def stale_inputs(prov: Provenance) -> list[InputRef]:
    """Recorded inputs that still exist at their path but whose content has changed."""
    changed = []
    for ref in prov.inputs:
        p = Path(ref.path)
        if p.is_file() and file_sha256(p) != ref.sha256:
            changed.append(ref)
    return changed


@contextlib.contextmanager
def open_artifact(
    path: str | Path,
    kind: str,
    versions: tuple[int, ...],
    *,
    check_fresh: bool = True,
) -> Iterator[tuple[h5py.File, Provenance]]:
    """Open an artifact for reading after checking its kind, schema version and freshness.

    Anything the reader in the ``with`` block trips over (a missing attribute, a dataset of
    the wrong type, a damaged chunk) becomes one :class:`ArtifactError` line naming the file.
    """
    path = Path(path)
    found, version = peek_kind(path)
    if found != kind:
        raise ArtifactError(f"{path} is a '{found}' artifact, expected a '{kind}' artifact")
    if version not in versions:
        raise ArtifactError(
            f"{path} has {kind} schema version {version}; this fgs reads version(s) "
            f"{', '.join(map(str, versions))} (re-run the stage that wrote it)"
        )
    with corrupt_guard(path), h5py.File(path, "r") as f:
        prov = Provenance.from_attrs(f.attrs)
        if check_fresh:
            stale = stale_inputs(prov)
            if stale:
                ref = stale[0]
                raise ArtifactError(
                    f"{path} is stale: its input {ref.role} ({ref.path}) has changed since it "
                    f"was written (re-run `fgs {prov.stage}`)"
                )
        yield f, prov


def read_array(group: h5py.Group, name: str, dtype: Any = None) -> np.ndarray:
    """A dataset as a numpy array (with a one-line error if it is missing or not numeric)."""
    if name not in group:
        raise ArtifactError(f"{group.file.filename}: dataset {group.name}/{name} is missing")
    ds = group[name]
    if not isinstance(ds, h5py.Dataset):
        raise ArtifactError(f"{group.file.filename}: {group.name}/{name} is not a dataset")
    arr = ds[()]
    if dtype is not None:
        if h5py.check_string_dtype(ds.dtype) is not None or ds.dtype.kind not in "fiub":
            raise ArtifactError(f"{group.file.filename}: dataset {group.name}/{name} holds "
                                f"{ds.dtype}, expected numbers")
        return np.asarray(arr, dtype=dtype)
    return np.asarray(arr)


def read_strings(group: h5py.Group, name: str) -> list[str]:
    """A 1-D dataset of strings as a list (one-line error when missing or of another type)."""
    where = f"{group.file.filename}: dataset {group.name}/{name}"
    if name not in group or not isinstance(group[name], h5py.Dataset):
        raise ArtifactError(f"{where} is missing")
    ds = group[name]
    if ds.ndim != 1 or h5py.check_string_dtype(ds.dtype) is None:
        raise ArtifactError(f"{where} holds {ds.dtype} of shape {ds.shape}, expected a list of "
                            "strings")
    return [v.decode(errors="replace") if isinstance(v, bytes) else str(v) for v in ds[()]]


def require_attrs(f: h5py.File, path: str | Path, names: tuple[str, ...]) -> None:
    """Refuse an artifact missing one of the root attributes its kind documents."""
    for name in names:
        if name not in f.attrs:
            raise ArtifactError(f"{path}: root attribute {name} is missing")


def require(arr: np.ndarray, where: str, shape: tuple[int | None, ...] | None = None, *,
            finite: bool = False, index_range: tuple[int, int] | None = None) -> np.ndarray:
    """Check a read array: ``shape`` (``None`` = any length), finiteness, ``lo <= v < hi``."""
    if shape is not None and (arr.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(arr.shape, shape, strict=True))):
        want = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
        raise ArtifactError(f"{where} has shape {arr.shape}, expected {want}")
    if finite and arr.size and not np.isfinite(arr).all():
        raise ArtifactError(f"{where} holds NaN or infinite values")
    if index_range is not None and arr.size:
        lo, hi = index_range
        if arr.min() < lo or arr.max() >= hi:
            raise ArtifactError(f"{where} holds indices {arr.min()}..{arr.max()}, expected "
                                f"{lo}..{hi - 1}")
    return arr


def write_array(group: h5py.Group, name: str, data: Any, **attrs: Any) -> h5py.Dataset:
    """Write a dataset, compressed when large, with attributes (``unit``, ``frame``, ``doc``)."""
    arr = np.asarray(data)
    kwargs: dict[str, Any] = {}
    if arr.size >= 4096 and arr.dtype.kind in "fiub":
        kwargs = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    ds = group.create_dataset(name, data=arr, **kwargs)
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


def attr_str(attrs: Mapping[str, Any], key: str, default: str = "") -> str:
    v = attrs.get(key, default)
    return v.decode() if isinstance(v, bytes) else str(v)
