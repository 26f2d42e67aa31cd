"""`make reproduce` runs each experiment at the run counts the versioned report was made with,
so regenerating the report at other counts without the Makefile (or the other way round) fails
here instead of leaving a `make reproduce` that matches no report."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "docs" / "report" / "REPORT.md"
MAKEFILE = ROOT / "Makefile"
EXPERIMENTS = ("table", "tolerance", "noisy", "partial", "curves", "ablation")


def report_runs() -> dict[str, int]:
    """{experiment: runs} from the report's 'runs per object, size and method' line."""
    line = next(ln for ln in REPORT.read_text().splitlines()
                if ln.startswith("- runs per object, size and method:"))
    return {name: int(n) for name, n in re.findall(r"(\w+) (\d+)", line.split(":", 1)[1])}


def report_views() -> int:
    """Fig. 12's 'up to N views' in the report's heading."""
    m = re.search(r"^## Fig\. 12 .*up to (\d+) views", REPORT.read_text(), re.M)
    assert m, "the report's Fig. 12 heading names no view count"
    return int(m.group(1))


def makefile_defaults() -> dict[str, str]:
    """``NAME ?= value`` lines of the Makefile."""
    return dict(re.findall(r"^(\w+) \?= (.*)$", MAKEFILE.read_text(), re.M))


def test_the_report_line_is_read_whole():
    runs = report_runs()
    assert set(EXPERIMENTS) <= set(runs)
    assert all(n >= 1 for n in runs.values())


def test_makefile_runs_each_experiment_at_the_reports_count():
    runs, make = report_runs(), makefile_defaults()
    for name in EXPERIMENTS:
        assert int(make[f"RUNS_{name}"]) == runs[name], name
    assert int(make["PARTIAL_VIEWS"]) == report_views()
    assert "EVAL_RUNS" not in make  # unset: the per-experiment counts apply


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_passes_the_counts_and_eval_runs_overrides_them(tmp_path):
    def commands(*args: str) -> list[str]:
        out = subprocess.run(
            ["make", "-n", "-C", str(ROOT), f"REPORT_DIR={tmp_path}", "STAMP=Makefile",
             *[f"{tmp_path}/{e}.h5" for e in EXPERIMENTS], *args],
            capture_output=True, text=True, check=True).stdout
        return [ln for ln in out.splitlines() if " eval " in ln]

    runs = report_runs()
    lines = commands()
    assert len(lines) == len(EXPERIMENTS)
    for name in EXPERIMENTS:
        (line,) = [ln for ln in lines if f" eval {name} " in ln]
        assert f"--runs {runs[name]}" in line
        assert ("--views" in line) == (name == "partial")
    assert all("--runs 5" in ln for ln in commands("EVAL_RUNS=5"))
