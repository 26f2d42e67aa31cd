"""``python -m fgs.demo DIR`` (the end of ``make demo``): the result table of one pipeline run.

Reads every artifact the pipeline left in DIR (and the hand's reach file) through the same
summaries as ``fgs inspect`` and prints one table, then the recordings a user can open.
"""

from __future__ import annotations

import sys
from pathlib import Path

from fgs.artifacts.command import inspect_artifact

#: (file, label, [(summary key, shown as)])
ROWS = [
    ("fingertips.h5", "extract", [("n_points", "cloud points"), ("n_candidates", "candidates"),
                                  ("n_units", "fingertip units |Ω|"), ("radius", "fingertip radius m")]),
    ("hierarchy.h5", "hierarchy", [("level_sizes", "cells per level")]),
    ("plans.h5", "plan", [("runs", "runs"), ("success_rate", "hypothesis found"),
                          ("rounds_mean", "rounds (mean)"), ("time_per_round_s", "time/round s")]),
    ("grasps.h5", "realize", [("runs", "runs"), ("stable_rate", "stable"),
                              ("distinct_stable", "distinct stable grasps"),
                              ("hold_rate", "hold (of the stable)"),
                              ("rounds_mean", "rounds (mean)"), ("time_per_round_s", "time/round s")]),
]


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return " > ".join(_fmt(x) for x in v)
    return str(v)


def table(run_dir: Path, reach: Path | None = None) -> list[tuple[str, str, str]]:
    rows: list[tuple[str, str, str]] = []
    files = [(run_dir / f, label, keys) for f, label, keys in ROWS]
    if reach is not None:
        files.insert(2, (reach, "reach", [("n_samples", "reach samples"),
                                          ("acceptance_rate", "sampling acceptance")]))
    for path, label, keys in files:
        if not path.is_file():
            continue
        info = inspect_artifact(path)
        for key, shown in keys:
            if key in info:
                value = info[key]
                text = f"{100 * value:.0f} %" if key.endswith("_rate") else _fmt(value)
                rows.append((label, shown, text))
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m fgs.demo RUN_DIR [REACH_H5]", file=sys.stderr)
        return 2
    run_dir = Path(argv[0])
    reach = Path(argv[1]) if len(argv) > 1 else None
    rows = table(run_dir, reach)
    if not rows:
        print(f"fgs demo: no artifacts in {run_dir}", file=sys.stderr)
        return 1
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"\nfgs demo — {run_dir}")
    print(f"{'stage':<{w0}}  {'figure':<{w1}}  value")
    print(f"{'-' * w0}  {'-' * w1}  -----")
    for stage, shown, value in rows:
        print(f"{stage:<{w0}}  {shown:<{w1}}  {value}")
    recordings = sorted(run_dir.glob("*.rrd")) + (sorted(reach.parent.glob("*.rrd")) if reach else [])
    if recordings:
        print("\nrecordings (open with `rerun FILE`):")
        for r in recordings:
            print(f"  {r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
