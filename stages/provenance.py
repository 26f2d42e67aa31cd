"""Provenance: where an artifact came from (stage, config, seed, inputs with their hashes).

Plain data and hashing only — no h5py — so catalogue code, cores and notebooks can build and
compare provenance without the artifact layer. :mod:`fgs.artifacts.core` stores a
:class:`Provenance` as the root attributes of every artifact (``to_attrs`` / ``from_attrs``).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fgs import __version__
from fgs.errors import ArtifactError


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


def _text(attrs: Mapping[str, Any], key: str, default: str = "") -> str:
    v = attrs.get(key, default)
    if isinstance(v, bytes):
        try:
            return v.decode()
        except UnicodeDecodeError:
            raise ArtifactError(f"provenance attribute {key} is not UTF-8 text") from None
    if not isinstance(v, str):
        raise ArtifactError(f"provenance attribute {key} is a {type(v).__name__}, expected text")
    return v


def _json(attrs: Mapping[str, Any], key: str, default: str, kind: type) -> Any:
    try:
        value = json.loads(_text(attrs, key, default))
    except (ValueError, RecursionError):
        raise ArtifactError(f"provenance attribute {key} is not valid JSON") from None
    if not isinstance(value, kind):
        raise ArtifactError(f"provenance attribute {key} is a JSON {type(value).__name__}, "
                            f"expected a {kind.__name__}")
    return value


def _seed(attrs: Mapping[str, Any]) -> int:
    v = attrs.get("seed", -1)
    try:
        ok = float(v).is_integer() and not isinstance(v, (bool, str, bytes))
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ArtifactError("provenance attribute seed is not an integer")
    return int(v)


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
        """Parse stored attributes; :class:`ArtifactError` names the first corrupt one."""
        inputs = []
        for d in _json(attrs, "inputs", "[]", list):
            if not (isinstance(d, dict) and set(d) == {"role", "path", "sha256"}
                    and all(isinstance(v, str) for v in d.values())):
                raise ArtifactError("provenance attribute inputs holds an entry that is not "
                                    "{role, path, sha256}")
            inputs.append(InputRef(**d))
        return cls(
            stage=_text(attrs, "stage"),
            config=_json(attrs, "config", "{}", dict),
            seed=_seed(attrs),
            inputs=tuple(inputs),
            object=_json(attrs, "object", "{}", dict),
            fgs_version=_text(attrs, "fgs_version"),
            created=_text(attrs, "created"),
        )


__all__ = ["file_sha256", "InputRef", "Provenance"]
