"""The fgs command itself: help, version, error handling of `fgs inspect`."""

from __future__ import annotations

import h5py
import numpy as np

from fgs.cli import COMMANDS, main


def test_help_lists_every_stage(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("extract", "hierarchy", "reach", "plan", "realize", "eval", "inspect"):
        assert name in out
    assert set(COMMANDS) >= {"extract", "hierarchy", "reach", "plan", "realize", "eval"}


def test_version(capsys):
    assert main(["--version"]) == 0
    assert "fgs" in capsys.readouterr().out


def test_inspect_errors_are_one_line(tmp_path, capsys):
    assert main(["inspect", str(tmp_path / "missing.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fgs: error:") and "does not exist" in err and "\n" not in err
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = np.zeros(3)
    assert main(["inspect", str(plain)]) == 2
    assert "not an fgs artifact" in capsys.readouterr().err


def test_unknown_command_fails(capsys):
    assert main(["frobnicate"]) == 2
