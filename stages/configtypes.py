"""Typed, validated configuration sections.

Each ``pipeline.yaml`` section maps to a frozen dataclass whose fields are declared with
:func:`param`: a default, a one-line doc, and optional bounds or choices. :func:`build`
turns a plain mapping into such a dataclass and rejects unknown keys, wrong types and
out-of-range values with the full key path in the message, e.g.::

    pipeline.yaml: extract.planarity_max = -1.0 is out of range (expected >= 0)

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``tuple[float, ...]``,
``tuple[int, ...]``, ``tuple[str, ...]``, ``float | None`` style optionals, nested config
dataclasses, and ``dict[str, <config dataclass>]``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any

from fgs.errors import ConfigError

_MISSING = dataclasses.MISSING

#: Integers are stored as int64 in artifacts; anything beyond is refused at load.
INT_LIMIT = 2**63 - 1


def param(
    default: Any = _MISSING,
    doc: str = "",
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple | None = None,
    default_factory: Any = _MISSING,
) -> Any:
    """Declare a config field with its documentation and admissible values."""
    meta = {"doc": doc, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices}
    if default_factory is not _MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_docs(cls: type) -> dict[str, str]:
    """``{field name: doc}`` for a config dataclass (used by ``fgs config --doc``)."""
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _short(value: Any) -> str:
    """``repr`` cut to a line: a 5 000-digit value must not flood the message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number_text(text: str) -> Any:
    """``1e9`` or ``1e-9`` as a number: YAML 1.1 reads exponents without a dot as strings."""
    stripped = text.strip()
    if len(stripped) <= 40 and stripped.lower() not in ("nan", "inf", "-inf", "+inf", "infinity"):
        try:
            return float(stripped)
        except ValueError:
            pass
    return text


def _coerce(value: Any, tp: Any, key: str, source: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], key, source)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, key, source)
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: {key} must be a mapping, got {_short(value)}")
        return {str(k): _coerce(v, args[1], f"{key}.{k}", source) for k, v in value.items()}
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(f"{source}: {key} must be a list, got {_short(value)}")
        elem = args[0]
        return tuple(_coerce(v, elem, f"{key}[{i}]", source) for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be true or false, got {_short(value)}")
        return value
    if tp in (int, float) and isinstance(value, str):
        value = _number_text(value)
    if tp is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {key} must be an integer, got {_short(value)}")
        if abs(value) > INT_LIMIT:
            raise ConfigError(f"{source}: {key} = {_short(value)} is too large (expected |value| < 2**63)")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{source}: {key} must be a number, got {_short(value)}")
        if isinstance(value, int) and abs(value) > INT_LIMIT:
            raise ConfigError(f"{source}: {key} = {_short(value)} is too large")
        if not math.isfinite(value):
            raise ConfigError(f"{source}: {key} = {value!r} must be a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {key} must be a string, got {_short(value)}")
        return value
    raise TypeError(f"unsupported config type {_type_name(tp)} for {key}")


def _check_range(value: Any, meta: Mapping[str, Any], key: str, source: str) -> None:
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(
            f"{source}: {key} = {_short(value)} is not one of {', '.join(map(repr, choices))}"
        )
    items = value if isinstance(value, tuple) else (value,)
    for v in items:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            continue
        for op, bound, ok in (
            (">=", meta.get("ge"), lambda a, b: a >= b),
            (">", meta.get("gt"), lambda a, b: a > b),
            ("<=", meta.get("le"), lambda a, b: a <= b),
            ("<", meta.get("lt"), lambda a, b: a < b),
        ):
            if bound is not None and not ok(v, bound):
                raise ConfigError(
                    f"{source}: {key} = {_short(value)} is out of range (expected {op} {bound})"
                )


def build(cls: type, mapping: Any, prefix: str = "", source: str = "config") -> Any:
    """Validate ``mapping`` against the config dataclass ``cls`` and instantiate it.

    ``prefix`` is the key path of this section (``"extract"``) used in messages; ``source``
    names the file. Missing keys take their defaults; unknown keys are errors.
    """
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{source}: {prefix or 'top level'} must be a mapping, got {_short(mapping)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(map(str, mapping)) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(
            f"{source}: unknown key {where}{unknown[0][:60]} (known keys: {', '.join(sorted(fields))})"
        )
    kwargs = {}
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in mapping:
            value = _coerce(mapping[name], hints[name], key, source)
        elif f.default is not _MISSING:
            value = f.default
        elif f.default_factory is not _MISSING:
            value = f.default_factory()
        else:
            raise ConfigError(f"{source}: missing required key {key}")
        _check_range(value, f.metadata, key, source)
        kwargs[name] = value
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        problem = check()
        if problem:
            raise ConfigError(f"{source}: {prefix + ': ' if prefix else ''}{problem}")
    return obj


def to_dict(obj: Any) -> Any:
    """A config dataclass as plain JSON-able data (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj
