"""`fgs eval partial --views N` on a fake pipeline: a run adds a view only when it found no grasp."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.artifacts.core import Provenance
from fgs.config import load_config
from fgs.eval import experiments
from fgs.eval.outcome import RunOutcome, Space
from fgs.eval.pipeline import partial_views as parse_views
from fgs.eval.report import build_report
from fgs.eval.results import table_rows
from fgs.eval.views import views_source

RUNS = 6


class ViewsPipeline:
    """Run i finds a grasp once it has 1 + i % 3 views; planned runs with even i are stable."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.asked: list[tuple[str, list[int]]] = []

    def space(self, name, size, source="mesh"):
        k, _ = parse_views(source)
        pts = np.random.default_rng(k).normal(size=(100 * k, 3)) * 0.05
        return Space(name, size, 0.0115, source, np.zeros((0, 3)), np.zeros((0, 3), int),
                     pts, pts / np.linalg.norm(pts, axis=1, keepdims=True), 10 * k, np.zeros(3),
                     0.1, observed=pts)

    def runs(self, space, n, method, stream, realize=True, tick=None, ids=None):
        k, _ = parse_views(space.source)
        ids = list(range(n)) if ids is None else ids
        self.asked.append((space.source, list(ids)))
        out = []
        for i in ids:
            planned = k >= 1 + i % 3
            c = space.points[:3]
            nan = np.full((3, 3), np.nan)
            out.append(RunOutcome(
                planned=planned, rounds=2, plan_time_s=0.2,
                contacts=c if planned else nan, contact_normals=c if planned else nan,
                q_plan=0.1, r_plan=0.1, theta_plan=0.1, realized=planned,
                stable=planned and i % 2 == 0, q_real=0.1, realized_contacts=c if planned else nan,
                realize_time_s=0.1, reason="" if planned else "no hypothesis passed",
                trace={"theta": np.zeros(1), "q": np.zeros(1), "r": np.zeros(1),
                       "level": np.zeros(1, int)}, error_trace=np.zeros(1),
                round_reasons=("",)))
            if tick:
                tick(space.name)
        return out


@pytest.fixture(scope="module")
def result():
    cfg = load_config(None, ["eval.tolerance_objects=[bunny]", "eval.partial_views=3"])
    pipe = ViewsPipeline(cfg)
    ticks: list[str] = []
    res = experiments.partial(pipe, RUNS, ticks.append)
    assert len(ticks) == experiments.work_units(cfg, "partial", RUNS)
    return pipe, res


def test_only_runs_without_a_grasp_get_another_view(result):
    pipe, _ = result
    assert pipe.asked == [(views_source(1, 3), [0, 1, 2, 3, 4, 5]),
                          (views_source(2, 3), [1, 2, 4, 5]),
                          (views_source(3, 3), [2, 5])]


def test_stable_share_grows_with_the_views_allowed(result):
    _, res = result
    rows = table_rows(res.tables["partial_views"])
    assert [r["views"] for r in rows] == [1, 2, 3]
    assert [r["runs_needing"] for r in rows] == [2, 2, 2]
    # stable: even runs once planned -> 0 and 3 (k=1: run 0), 4 (k=2), 2 (k=3)
    assert [r["stable_pct"] for r in rows] == pytest.approx([100 / 6, 200 / 6, 300 / 6])
    assert [r["planned_pct"] for r in rows] == pytest.approx([200 / 6, 400 / 6, 100.0])
    assert rows[0]["azimuths_deg"] == "45" and rows[2]["azimuths_deg"] == "45, 165, 285"
    main = table_rows(res.tables["partial"])[0]
    assert main["stable_pct"] == pytest.approx(50.0) and main["views_mean"] == pytest.approx(2.0)
    assert main["planned_observed_pct"] == pytest.approx(100.0)
    np.testing.assert_array_equal(res.series["bunny/views_used"], [1, 2, 3, 1, 2, 3])


def test_report_shows_the_views_table(result):
    _, res = result
    prov = Provenance(stage="eval", config={"eval": {"runs": RUNS}}, seed=7)
    text = build_report(None, {"partial": (res, prov)}, {}, {})
    assert "stable % within k" in text and "45, 165, 285" in text and "up to 3 views" in text
    # the first table's outcome is over up to 3 views; the single-view share is shown apart
    head = next(line for line in text.splitlines() if line.startswith("| object | #units"))
    assert "stable % on one view" in head and "stable % within up to 3 views" in head
    row = next(line for line in text.splitlines() if line.startswith("| bunny |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "17" and cells[5] == "50"  # 1 of 6 runs on view 1; 3 of 6 within 3
    assert "(one view, then up to 3 views)" in text
