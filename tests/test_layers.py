"""The layers docs/ARCHITECTURE.md promises, checked on the source.

The pure cores (numpy/scipy in, frozen records out) must not reach h5py, click, pybullet, rerun
or matplotlib — neither directly nor through another fgs module, nor in a lazy import inside a
function. The check reads the import statements (``ast``), so it needs no optional package and
fails on a new import the moment it is written.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "stages"
BANNED = {"h5py", "click", "pybullet", "pybullet_data", "rerun", "matplotlib"}

#: The pure layers: every stage's core and its numeric helpers, and the shared plain modules.
CORES = [
    "fgs.errors", "fgs.rng", "fgs.configtypes", "fgs.config", "fgs.provenance",
    "fgs.geometry.transforms", "fgs.geometry.sampling", "fgs.geometry.normals",
    "fgs.geometry.neighbours",
    "fgs.objects.load", "fgs.objects.catalogue", "fgs.objects.milkbox",
    "fgs.extract.core", "fgs.extract.reference", "fgs.extract.cloud", "fgs.extract.pipeline",
    "fgs.hierarchy.core",
    "fgs.hand.model", "fgs.hand.kinematics", "fgs.hand.coupling", "fgs.hand.shapes",
    "fgs.reach.core", "fgs.reach.code", "fgs.reach.query",
    "fgs.quality.core", "fgs.quality.facets",
    "fgs.plan.core", "fgs.plan.search", "fgs.plan.space", "fgs.plan.checks",
    "fgs.realize.core", "fgs.realize.contacts", "fgs.realize.descent", "fgs.realize.hold",
    "fgs.realize.distinct",
    "fgs.export.core", "fgs.render.camera", "fgs.render.core",
    "fgs.sensor.core",
]


def module_file(name: str) -> Path | None:
    parts = name.split(".")[1:]
    if not parts:
        return SRC / "__init__.py"
    rel = Path(*parts)
    for candidate in (SRC / rel.with_suffix(".py"), SRC / rel / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imports_of(name: str) -> set[str]:
    """Every module named by an import statement anywhere in ``name`` (lazy ones included)."""
    path = module_file(name)
    assert path is not None, name
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found.add(base)
            # `from fgs.x import y` may import the submodule fgs.x.y
            found.update(f"{base}.{alias.name}" for alias in node.names
                         if module_file(f"{base}.{alias.name}") is not None
                         and base.startswith("fgs"))
    return found


def closure(name: str) -> dict[str, list[str]]:
    """External top-level packages reached from ``name``, each with the chain that reaches it."""
    seen: dict[str, list[str]] = {}
    external: dict[str, list[str]] = {}
    stack = [(name, [name])]
    while stack:
        mod, chain = stack.pop()
        if mod in seen:
            continue
        seen[mod] = chain
        for imp in imports_of(mod):
            if imp.split(".")[0] == "fgs":
                # importing fgs.a.b runs fgs/__init__ and fgs/a/__init__ too
                parts = imp.split(".")
                for i in range(1, len(parts) + 1):
                    sub = ".".join(parts[:i])
                    if module_file(sub) is not None and sub not in seen:
                        stack.append((sub, chain + [sub]))
            else:
                external.setdefault(imp.split(".")[0], chain)
    return external


@pytest.mark.parametrize("core", CORES)
def test_cores_stay_free_of_io_and_ui_libraries(core):
    reached = closure(core)
    bad = {pkg: " -> ".join(chain) for pkg, chain in reached.items() if pkg in BANNED}
    assert not bad, f"{core} reaches {bad}"


def test_the_check_sees_a_banned_import():
    # The test must be able to fail: the artifact layer does import h5py.
    assert "h5py" in closure("fgs.artifacts.core")
    assert "click" in closure("fgs.cliutil")
