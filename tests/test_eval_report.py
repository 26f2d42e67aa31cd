"""Experiments, the eval artifact, plots and REPORT.md on a fake pipeline with known outcomes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgs.artifacts import evalresults
from fgs.artifacts.core import Provenance
from fgs.config import load_config
from fgs.eval import experiments
from fgs.eval.outcome import RunOutcome, Space
from fgs.eval.plots import PLOTS
from fgs.eval.report import build_report
from fgs.eval.results import make_table, table_rows, write_csv
from fgs.eval.sections import _rounds_note, md_table, rounds_se


def sphere_cloud(n: int = 3000, radius: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    p = radius * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                           np.cos(phi)], 1)
    return p, p / radius


class FakePipeline:
    """Every odd run is unstable; rounds = 1 + run % 3; 0.1 s per round."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.calls = []
        self.variants = []

    def space(self, name, size, source="mesh"):
        if name == "empty":
            from fgs.errors import NoResultError
            raise NoResultError("no fingertip units found on empty")
        pts, nrm = sphere_cloud()
        return Space(name, size, 0.0115 if size == "r1" else 0.024, source, np.zeros((0, 3)),
                     np.zeros((0, 3), int), pts, nrm, 100, np.zeros(3), 0.05,
                     observed=pts[pts[:, 0] > 0])

    def variant(self, **sections):
        self.variants.append(sections)
        return self

    def close(self):
        pass

    def runs(self, space, n, method, stream, realize=True, tick=None):
        self.calls.append((space.name, space.size, space.source, n, method, stream))
        a = 2 * np.pi * np.arange(3) / 3
        nrm = np.stack([np.cos(a), np.sin(a), np.zeros(3)], 1)
        out = []
        for i in range(n):
            out.append(RunOutcome(
                planned=True, rounds=1 + i % 3, plan_time_s=0.1 * (1 + i % 3),
                contacts=0.05 * nrm, contact_normals=nrm, q_plan=0.2, r_plan=0.05,
                theta_plan=0.18, realized=realize, stable=realize and i % 2 == 0,
                q_real=0.15 if i % 2 == 0 else 0.0, realized_contacts=0.05 * nrm,
                realize_time_s=0.5, reason="" if i % 2 == 0 else "links touch: palm",
                trace={"theta": np.linspace(0, 0.2, 40), "q": np.linspace(0, 0.25, 40),
                       "r": np.linspace(0.2, 0.1, 40), "level": np.repeat([3, 2, 1, 0], 10)},
                error_trace=np.array([0.01, 0.006, 0.007, 0.002]),
                round_reasons=("collision",) * (i % 3) + ("",)))
            if tick:
                tick(space.name)
        return out


@pytest.fixture(scope="module")
def cfg():
    return load_config(None, ["eval.objects=[bunny, empty]", "eval.tolerance_objects=[bunny]",
                              "eval.ablation_objects=[bunny]", "eval.tolerance_perturbations=10"])


@pytest.fixture(scope="module")
def results(cfg):
    pipe = FakePipeline(cfg)
    ticks = []
    out = {name: fn(pipe, 4, ticks.append) for name, fn in experiments.EXPERIMENTS.items()}
    total = sum(experiments.work_units(cfg, name, 4) for name in experiments.EXPERIMENTS)
    assert len(ticks) == total
    return out


def test_table_summarises_runs(results):
    rows = {(r["object"], r["size"]): r for r in table_rows(results["table"].tables["table"])}
    r = rows[("bunny", "r1")]
    assert r["stable_pct"] == 50.0
    assert r["rounds_mean"] == pytest.approx((1 + 2 + 3 + 1) / 4)
    assert r["time_per_round_s"] == pytest.approx(0.1)
    assert r["paper_stable_pct"] == 100.0 and r["paper_units"] == 293
    assert rows[("empty", "r1")]["units"] == 0
    assert "empty/r1/mesh" in results["table"].meta["failures"]


def test_tolerance_on_an_equator_grasp_is_high(results):
    rows = table_rows(results["tolerance"].tables["tolerance"])
    assert [r["range_r"] for r in rows] == [1.0, 2.0]
    assert rows[0]["stable_pct_mean"] > 90
    assert rows[0]["grasps"] == 4


def test_partial_reports_observed_share(results):
    r = table_rows(results["partial"].tables["partial"])[0]
    # Fake contacts: one at +x (observed half), two at 120/240 deg (x < 0: unobserved).
    assert r["planned_observed_pct"] == pytest.approx(100 / 3)


def test_ablation_has_one_row_per_method_then_per_variant(results):
    rows = table_rows(results["ablation"].tables["ablation"])
    assert [r["method"] for r in rows] == ["multilevel", "flat", "random"] + ["multilevel"] * 4
    assert [(r["code"], r["final_check"]) for r in rows[3:]] == [
        ("paper", "code"), ("paper", "fit"), ("complete", "code"), ("complete", "fit")]
    # Every executed fake hypothesis alternates stable / not: a precision of 50 %.
    assert all(r["precision_pct"] == 50.0 for r in rows)


def test_artifact_round_trip_csv_and_plots(results, tmp_path):
    prov = Provenance(stage="eval", config={"eval": {"runs": 4}}, seed=7)
    for name, res in results.items():
        path = evalresults.write(tmp_path / f"{name}.h5", res, prov)
        back, p2 = evalresults.read(path)
        assert back.experiment == name and p2.seed == 7
        for tname, table in res.tables.items():
            for col, values in table.items():
                if values.dtype == object:
                    assert list(back.tables[tname][col]) == list(values)
                else:
                    np.testing.assert_array_equal(back.tables[tname][col], values)
        for k, v in res.series.items():
            np.testing.assert_array_equal(back.series[k], v)
        for tname, table in back.tables.items():
            csv = write_csv(tmp_path / f"{tname}.csv", table).read_text().splitlines()
            assert csv[0].split(",") == list(table)
            assert len(csv) == 1 + len(next(iter(table.values())))
        for png in PLOTS[name](back, tmp_path):
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert evalresults.summary(tmp_path / "table.h5")["experiment"] == "table"


def test_report_puts_paper_numbers_beside_ours(results):
    prov = Provenance(stage="eval", config={"eval": {"runs": 4}}, seed=7)
    text = build_report(None, {k: (v, prov) for k, v in results.items()},
                        {"cpu": "test cpu", "cores": 2, "python": "3"},
                        {"table": ["table.png"]}, runtime_s=120.0)
    assert "| bunny (r1) | 100 | 293 | 50 | 100 |" in text
    assert "![table](table.png)" in text
    assert "2.0 min" in text and "test cpu" in text and "seed: 7" in text
    # Computed discussion: 50 % here vs 100 % in the paper on the one comparable row.
    assert "50 % here against 100 % in the paper (lower by 50 points)" in text
    assert "Θ goes from 0.000 to 0.200 (best 0.200) over 40 iterations; it increases overall" in text
    assert "with 0 decreases" in text
    assert "The methods do not differ in stable share" in text  # the fake's methods are equal
    assert "The lowest stable share here is 50 % (all 2 rows)" in text
    assert "1 overshoots" in text
    # bunny r1 + r2, runs 0..3: rounds 1, 2, 3, 1 -> 3 collisions of 7 rounds each.
    assert "Final check over all 14 rounds: passed 57 %, collision 43 %." in text
    assert "4× links touch: palm" in text
    for title in ("Fig. 6", "Fig. 9", "Fig. 11", "Fig. 12", "Fig. 13", "Ablation"):
        assert title in text
    # Fig. 6's and Fig. 11's rounds carry their standard error
    for title in ("Fig. 6", "Fig. 11"):
        assert " ± " in text.split(f"## {title}")[1].split("\n## ")[0]


def test_report_on_a_missing_experiment_says_so(results):
    prov = Provenance(stage="eval", seed=7)
    text = build_report(None, {"table": (results["table"], prov)}, {}, {})
    assert "Not run: tolerance, noisy, partial, curves, ablation, hold." in text


def test_rounds_carry_their_standard_error_and_the_note_names_rows_beyond_two():
    # std 3 over 100 runs that planned of 100: 0.3; 50 of 100 planned: 3 / sqrt(50).
    row = {"object": "plane", "size": "r1", "runs": 100, "planned_pct": 100.0,
           "rounds_mean": 4.0, "rounds_std": 3.0, "paper_rounds": 3.0}
    assert rounds_se(row) == pytest.approx(0.3)
    assert rounds_se({**row, "planned_pct": 50.0}) == pytest.approx(3.0 / np.sqrt(50.0))
    assert np.isnan(rounds_se({**row, "runs": 1}))
    assert np.isnan(rounds_se({**row, "planned_pct": np.nan}))
    near = {**row, "object": "cup", "rounds_mean": 3.5}        # 0.5 above: within 2 × 0.3
    below = {**row, "object": "box", "rounds_mean": 2.0}
    note = _rounds_note([row, near, below])
    assert "more than two: plane (r1: 4.00 ± 0.30 vs 3.00)" in note
    assert "above it within two: 1 row " in note and "cup" not in note and "box" not in note
    assert _rounds_note([below]) is None


def test_make_table_and_md_table():
    t = make_table([{"a": 1, "b": "x"}, {"a": None, "b": "y"}])
    assert np.isnan(t["a"][1]) and list(t["b"]) == ["x", "y"]
    assert md_table(["a"], [[1.234]]).splitlines()[-1] == "| 1.23 |"
    _ = dataclasses  # keep the import for fixtures that may replace configs


class BrokenPipeline(FakePipeline):
    """The planner refuses every space: each experiment still finishes with the failure noted."""

    def variant(self, **sections):
        self.variants.append(sections)
        return self

    def close(self):
        pass

    def runs(self, space, n, method, stream, realize=True, tick=None):
        from fgs.errors import InputError

        if tick:
            tick(space.name)  # one run done before the failure
        raise InputError(f"the hierarchy of {space.name} has 2 fingertip unit(s)")


def test_a_failing_stage_is_a_noted_result_not_a_crash(cfg):
    pipe = BrokenPipeline(cfg)
    prov = Provenance(stage="eval", seed=7)
    results = {}
    for name, fn in experiments.EXPERIMENTS.items():
        ticks = []
        res = fn(pipe, 3, ticks.append)
        assert len(ticks) == experiments.work_units(cfg, name, 3), name
        assert any("2 fingertip unit(s)" in v for v in res.meta["failures"].values()), name
        results[name] = (res, prov)
    text = build_report(None, results, {}, {})
    assert "No run to show." in text
    assert "2 fingertip unit(s)" in text


def _fig6(rows):
    from fgs.eval.results import EvalResult

    return EvalResult("table", tables={"table": make_table(rows)}, meta={"runs": 10})


def test_seed_tables_are_combined_row_by_row():
    from fgs.eval.seeds import combine

    rows = combine({
        7: [{"object": "a", "size": "r1", "runs": 10, "stable_pct": 90.0, "rounds_mean": 2.0,
             "paper_stable_pct": 95.0, "paper_rounds": 1.5},
            {"object": "b", "size": "r2", "runs": 10, "stable_pct": None, "rounds_mean": None}],
        8: [{"object": "a", "size": "r1", "runs": 10, "stable_pct": 100.0, "rounds_mean": 4.0,
             "paper_stable_pct": 95.0, "paper_rounds": 1.5},
            {"object": "b", "size": "r2", "runs": 0, "stable_pct": None}]})
    a, b = rows
    assert (a["stable_pct_s7"], a["stable_pct_s8"], a["stable_pct_mean"]) == (90, 100, 95)
    assert (a["stable_pct_min"], a["rounds_mean_mean"], a["rounds_mean_max"]) == (90, 3, 4)
    # runs without a stable grasp count 0 %; a seed without runs is missing, not 0
    assert b["stable_pct_s7"] == 0 and np.isnan(b["stable_pct_s8"]) and b["stable_pct_mean"] == 0
    assert np.isnan(b["rounds_mean_mean"]) and np.isnan(b["paper_stable_pct"])


def test_make_seeds_tables_get_a_report_section_and_a_csv(tmp_path):
    from fgs.eval.store import load_seed_tables, write_report_for

    for seed, stable in ((7, 90.0), (9, 100.0)):
        (tmp_path / f"seed-{seed}").mkdir()
        evalresults.write(tmp_path / f"seed-{seed}" / "table.h5", _fig6([
            {"object": "bunny", "size": "r1", "runs": 10, "stable_pct": stable,
             "rounds_mean": 2.0, "paper_stable_pct": 100.0, "paper_rounds": 1.64}]),
            Provenance(stage="eval", config={"eval": {"runs": 10}}, seed=seed))
    assert sorted(load_seed_tables(tmp_path)) == [7, 9]
    text = write_report_for(tmp_path).read_text()  # no other results: the seeds alone
    assert "## Fig. 6 at several seeds" in text
    assert "| bunny (r1) | 90 | 100 | 95.0 | 100 | 2.00 | 2.00 | 2.00 | 1.64 |" in text
    assert "90.0 % at seed 7, 100.0 % at seed 9" in text
    assert "At or above the paper's stable share at every seed: 0 of 1 rows." in text
    csv_rows = (tmp_path / "seeds.csv").read_text().splitlines()
    assert len(csv_rows) == 2 and "stable_pct_s9" in csv_rows[0]
    # a second table of one seed is refused with one line
    (tmp_path / "seed-7b").mkdir()
    (tmp_path / "seed-7b" / "table.h5").write_bytes((tmp_path / "seed-7" / "table.h5")
                                                     .read_bytes())
    from fgs.errors import InputError

    with pytest.raises(InputError, match="a second table of seed 7"):
        load_seed_tables(tmp_path)
