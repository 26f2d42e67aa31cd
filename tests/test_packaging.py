"""The packaging configuration: setuptools' package discovery does not follow the
``fgs = stages`` mapping, so pyproject.toml lists every package by hand. A directory left out
is either missing from a wheel or (a directory of data files) installed with a deprecation
warning; this keeps the list and the tree in step."""

from __future__ import annotations

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_source_directory_is_a_listed_package():
    cfg = _config()
    assert cfg["package-dir"] == {"fgs": "stages"}
    src = ROOT / "stages"
    tree = {"fgs"} | {
        "fgs." + ".".join(p.relative_to(src).parts)
        for p in src.rglob("*") if p.is_dir() and "__pycache__" not in p.parts}
    assert set(cfg["packages"]) == tree


def test_package_data_globs_match_files():
    cfg = _config()
    for package, globs in cfg["package-data"].items():
        folder = ROOT / "stages" / Path(*package.split(".")[1:])
        for pattern in globs:
            assert list(folder.glob(pattern)), f"{package}: {pattern} matches no file"
