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
import datetime as _dt
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fgs import __version__
from fgs.errors import ArtifactError, InputError

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True)
class InputRef:
    """A file a stage read: its role (``fingertips``, ``mesh``...), absolute path and hash."""

    role: str
    path: str
    sha256: str

    @classmethod
    def of(cls, role: str, path: str | Path) -> InputRef:
        p = Path(path).resolve()
        return cls(role=role, path=str(p), sha256=file_sha256(p))


@dataclass(frozen=True)
class Provenance:
    """Where an artifact came from. ``config`` holds the sections the stage used."""

    stage: str
    config: Mapping[str, Any] = field(default_factory=dict)
    seed: int = -1
    inputs: tuple[InputRef, ...] = ()
    object: Mapping[str, Any] = field(default_factory=dict)
    fgs_version: str = __version__
    created: str = ""

    def input(self, role: str) -> InputRef | None:
        for ref in self.inputs:
            if ref.role == role:
                return ref
        return None

    def to_attrs(self) -> dict[str, Any]:
        return {
            "stage": self.stage,
            "fgs_version": self.fgs_version,
            "created": self.created
            or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "seed": int(self.seed),
            "config": json.dumps(self.config, sort_keys=True),
            "inputs": json.dumps([ref.__dict__ for ref in self.inputs]),
            "object": json.dumps(dict(self.object), sort_keys=True),
        }

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> Provenance:
        def text(key: str, default: str = "") -> str:
            v = attrs.get(key, default)
            return v.decode() if isinstance(v, bytes) else str(v)

        return cls(
            stage=text("stage"),
            config=json.loads(text("config", "{}")),
            seed=int(attrs.get("seed", -1)),
            inputs=tuple(InputRef(**d) for d in json.loads(text("inputs", "[]"))),
            object=json.loads(text("object", "{}")),
            fgs_version=text("fgs_version"),
            created=text("created"),
        )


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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        # mkstemp creates 0600; an artifact is an ordinary file, readable as the umask allows.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def peek_kind(path: str | Path) -> tuple[str, int]:
    """``(kind, schema_version)`` of an fgs artifact, with one-line errors for non-artifacts."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist (expected an fgs artifact .h5 file)")
    if path.is_dir():
        raise InputError(f"{path} is a directory (expected an fgs artifact .h5 file)")
    with open(path, "rb") as fh:
        if fh.read(8) != HDF5_SIGNATURE:
            raise ArtifactError(f"{path} is not an HDF5 file (expected an fgs artifact)")
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("fgs_kind")
            version = f.attrs.get("schema_version")
    except OSError as exc:
        raise ArtifactError(f"{path} cannot be read as HDF5 ({exc.__class__.__name__})") from None
    if kind is None or version is None:
        raise ArtifactError(f"{path} is an HDF5 file but not an fgs artifact (no fgs_kind)")
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    return kind, int(version)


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
    """Open an artifact for reading after checking its kind, schema version and freshness."""
    path = Path(path)
    found, version = peek_kind(path)
    if found != kind:
        raise ArtifactError(f"{path} is a '{found}' artifact, expected a '{kind}' artifact")
    if version not in versions:
        raise ArtifactError(
            f"{path} has {kind} schema version {version}; this fgs reads version(s) "
            f"{', '.join(map(str, versions))} (re-run the stage that wrote it)"
        )
    with h5py.File(path, "r") as f:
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
    """A dataset as a numpy array (with a one-line error if it is missing)."""
    if name not in group:
        raise ArtifactError(f"{group.file.filename}: dataset {group.name}/{name} is missing")
    arr = group[name][()]
    return np.asarray(arr, dtype=dtype) if dtype is not None else np.asarray(arr)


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
