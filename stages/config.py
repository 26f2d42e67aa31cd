"""The pipeline configuration: ``pipeline.yaml`` as one typed, validated record.

Layout of the file (every section optional; missing keys take the documented defaults)::

    seed: 7                      # root seed; run i of a stage derives its generator from it
    fingertips: {r1: 0.0115, r2: 0.024}      # fingertip disc radii, m
    objects: {bunny: {path: data/objects/bunny.ply, ...}, ...}
    extract: {...}  hierarchy: {...}  reach: {...}  quality: {...}
    plan: {...}  realize: {...}  hold: {...}  sensor: {...}  eval: {...}  batch: {...}

Relative paths in the file are resolved against the file's directory. ``--set a.b=v`` overrides
one value (``v`` parsed as YAML) before validation, so overrides are checked like the file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from fgs.batch.config import BatchConfig
from fgs.configtypes import build, param, to_dict
from fgs.errors import ConfigError
from fgs.eval.config import EvalConfig
from fgs.extract.config import ExtractConfig
from fgs.hierarchy.config import HierarchyConfig
from fgs.plan.config import PlanConfig
from fgs.quality.config import QualityConfig
from fgs.reach.config import ReachConfig
from fgs.realize.config import RealizeConfig
from fgs.realize.hold import HoldConfig
from fgs.sensor.config import SensorConfig

#: The project root when running from a clone (stages/ sits directly below it).
PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG_NAME = "pipeline.yaml"
#: The default configuration shipped inside the package (a link to ./pipeline.yaml in a clone).
PACKAGE_CONFIG = Path(__file__).parent / DEFAULT_CONFIG_NAME


def data_home() -> Path:
    """Where the package's own configuration keeps its data (``data/objects/`` below it).

    ``$FGS_HOME`` when set; else the clone's root when fgs runs from a source tree; else
    ``$XDG_DATA_HOME/fgs`` (``~/.local/share/fgs``) for an installed package.
    """
    env = os.environ.get("FGS_HOME")
    if env:
        return Path(env).expanduser().resolve()
    if (PROJECT_ROOT / "pyproject.toml").is_file() and (PROJECT_ROOT / "stages").is_dir():
        return PROJECT_ROOT
    xdg = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(xdg).expanduser() / "fgs"


@dataclass(frozen=True)
class ObjectEntry:
    """One object of the catalogue."""

    path: str = param(doc="mesh or cloud file, relative to the config file's directory")
    description: str = param("", "what the object is and where it comes from")
    scale: float = param(1.0, "factor applied to the file's coordinates to get metres", gt=0, le=1e3)


@dataclass(frozen=True)
class PipelineConfig:
    """Everything a run of fgs depends on."""

    seed: int = param(7, "root seed of every stage's random generators", ge=0, le=2**63 - 1)
    fingertips: dict[str, float] = param(
        default_factory=lambda: {"r1": 0.0115, "r2": 0.024},
        doc="named fingertip disc radii, m (r1: pad centre to long edge, r2: to short edge)",
    )
    objects: dict[str, ObjectEntry] = param(default_factory=dict, doc="the object catalogue")
    extract: ExtractConfig = param(default_factory=ExtractConfig, doc="fgs extract")
    hierarchy: HierarchyConfig = param(default_factory=HierarchyConfig, doc="fgs hierarchy")
    reach: ReachConfig = param(default_factory=ReachConfig, doc="fgs reach")
    quality: QualityConfig = param(default_factory=QualityConfig, doc="grasp quality Q")
    plan: PlanConfig = param(default_factory=PlanConfig, doc="fgs plan")
    realize: RealizeConfig = param(default_factory=RealizeConfig, doc="fgs realize")
    hold: HoldConfig = param(default_factory=HoldConfig,
                             doc="the dynamic hold test (fgs realize --hold, fgs eval hold)")
    sensor: SensorConfig = param(default_factory=SensorConfig, doc="virtual depth sensor")
    eval: EvalConfig = param(default_factory=EvalConfig, doc="fgs eval")
    batch: BatchConfig = param(default_factory=BatchConfig, doc="fgs batch")
    #: Directory that relative paths are resolved against (not a file key).
    base_dir: str = param(".", "directory relative paths are resolved against (set by the loader)")

    def validate(self) -> str | None:
        for name, r in self.fingertips.items():
            if not r > 0:
                return f"fingertips.{name} = {r} must be > 0"
        if self.extract.fingertip not in self.fingertips:
            return f"extract.fingertip = {self.extract.fingertip!r} is not a key of fingertips"
        return None

    def resolve(self, path: str | Path) -> Path:
        """A path from the config, made absolute against the config file's directory."""
        p = Path(path).expanduser()
        return p if p.is_absolute() else Path(self.base_dir) / p

    def fingertip_radius(self, name_or_metres: str | float | None) -> tuple[str, float]:
        """``(label, radius m)`` for a fingertip size given as a name (r1, r2) or in metres."""
        if name_or_metres is None:
            name_or_metres = self.extract.fingertip
        if isinstance(name_or_metres, str) and name_or_metres in self.fingertips:
            return name_or_metres, float(self.fingertips[name_or_metres])
        try:
            r = float(name_or_metres)
        except (TypeError, ValueError):
            known = ", ".join(sorted(self.fingertips))
            raise ConfigError(
                f"fingertip size {name_or_metres!r} is neither a known size ({known}) nor a radius in m"
            ) from None
        if not 0 < r < 1:
            raise ConfigError(f"fingertip radius {r} m is out of range (expected 0 < r < 1)")
        return f"{r:g}m", r

    def section(self, name: str) -> dict[str, Any]:
        """One section as plain data, for provenance."""
        return to_dict(getattr(self, name))


#: Limits on what the loader reads: the file's size, one --set value's length.
MAX_CONFIG_BYTES = 1 << 20
MAX_OVERRIDE_CHARS = 1000


def _parse_override(item: str) -> tuple[list[str], Any]:
    if len(item) > MAX_OVERRIDE_CHARS:
        raise ConfigError(f"--set {item[:40]!r}...: longer than {MAX_OVERRIDE_CHARS} characters")
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected section.key=value")
    key, raw = item.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ConfigError(f"--set {item!r}: empty key")
    try:
        value = yaml.safe_load(raw)
    except (yaml.YAMLError, ValueError, RecursionError):
        value = raw
    return parts, value


def _duplicate_key(text: str) -> str | None:
    """``"section.key (lines a and b)"`` for the first key given twice in one mapping of the
    YAML document ``text``, else None (PyYAML keeps the last silently)."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    todo = [(root, "")]
    while todo:
        node, path = todo.pop()
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for key, value in node.value:
                name = str(key.value) if isinstance(key, yaml.ScalarNode) else "?"
                line = key.start_mark.line + 1
                if name in seen:
                    return f"{path}{name} (lines {seen[name]} and {line})"
                seen[name] = line
                todo.append((value, f"{path}{name}."))
        elif isinstance(node, yaml.SequenceNode):
            todo.extend((v, f"{path}[{i}].") for i, v in enumerate(node.value))
    return None


def find_config(path: str | Path | None = None) -> Path | None:
    """The config file to use: ``path``, else ./pipeline.yaml, else the package's own."""
    if path is not None:
        p = Path(path)
        if p.exists() and not p.is_file():
            raise ConfigError(f"config file {p} is not a regular file (expected a pipeline.yaml)")
        if not p.is_file():
            raise ConfigError(f"config file {p} does not exist (expected a pipeline.yaml)")
        return p
    for candidate in (Path.cwd() / DEFAULT_CONFIG_NAME, PACKAGE_CONFIG):
        if candidate.is_file():
            return candidate
    return None


def load_config(
    path: str | Path | None = None, overrides: tuple[str, ...] | list[str] = ()
) -> PipelineConfig:
    """Load, override and validate the pipeline configuration."""
    cfg_path = find_config(path)
    data: dict[str, Any] = {}
    source = "defaults"
    if cfg_path is not None:
        source = cfg_path.name
        if cfg_path.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"{cfg_path}: larger than {MAX_CONFIG_BYTES >> 20} MiB "
                              "(expected a pipeline.yaml)")
        try:
            text = cfg_path.read_bytes().decode("utf-8")
            loaded = yaml.safe_load(text)
            twice = _duplicate_key(text)
        except OSError as exc:
            raise ConfigError(f"{cfg_path}: cannot be read ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{cfg_path}: not UTF-8 text (expected a pipeline.yaml)") from None
        except yaml.YAMLError as exc:
            line = getattr(getattr(exc, "problem_mark", None), "line", None)
            where = f" at line {line + 1}" if line is not None else ""
            raise ConfigError(f"{cfg_path}: not valid YAML{where}") from None
        except (RecursionError, ValueError) as exc:
            raise ConfigError(f"{cfg_path}: not a usable YAML document "
                              f"({exc.__class__.__name__}: nested too deep or a value too long)"
                              ) from None
        if twice is not None:
            raise ConfigError(f"{cfg_path}: {twice} is given twice (expected each key once)")
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"{cfg_path}: expected a mapping of sections at the top level")
        data = loaded or {}
    if overrides:
        source = f"{source} (with --set)"
        # --set fingertips.r3=... adds a size; it must not drop the default sizes.
        data.setdefault("fingertips", dict(PipelineConfig().fingertips))
    for item in overrides:
        parts, value = _parse_override(item)
        node = data
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {item!r}: {p} is not a section")
            node = nxt
        node[parts[-1]] = value
    if "base_dir" in data:
        raise ConfigError(f"{source}: unknown key base_dir")
    # Relative paths of a user's file are relative to that file; those of the package's own
    # configuration to the data home (the clone, or ~/.local/share/fgs when installed).
    own = cfg_path is None or cfg_path == PACKAGE_CONFIG
    data["base_dir"] = str(data_home() if own else cfg_path.parent.resolve())
    return build(PipelineConfig, data, "", source)


def replace_section(cfg: PipelineConfig, name: str, **changes: Any) -> PipelineConfig:
    """A copy of ``cfg`` with fields of one section changed (validated again).

    ``None`` values are left out, so a command passes its options as they came from click
    (``None`` = not given); with nothing left to change, ``cfg`` itself is returned.
    """
    changes = {k: v for k, v in changes.items() if v is not None}
    if not changes:
        return cfg
    data = to_dict(cfg)
    data[name].update(changes)
    return build(PipelineConfig, data, "", "config")


__all__ = [
    "PipelineConfig",
    "ObjectEntry",
    "load_config",
    "find_config",
    "replace_section",
    "PROJECT_ROOT",
    "PACKAGE_CONFIG",
    "data_home",
]
