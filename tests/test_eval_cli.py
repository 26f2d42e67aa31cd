"""``fgs eval table --runs 2`` end to end on a tiny generated box, then ``fgs eval report``."""

from __future__ import annotations

import csv

import trimesh

from fgs.artifacts import evalresults
from fgs.cli import main


def test_eval_table_end_to_end_on_a_box(tmp_path):
    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.06, 0.06, 0.1)).export(mesh)
    out = tmp_path / "report"
    sets = [f"objects.box.path={mesh}", "eval.objects=[box]", "eval.sizes=[r2]",
            "reach.samples=3000", "plan.max_rounds=3", "plan.maxiter=20",
            "realize.descent_iters=5"]
    argv = ["eval", "table", "--runs", "2", "-o", str(out)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    result, prov = evalresults.read(out / "table.h5")
    assert prov.stage == "eval" and prov.config["experiment"] == "table"
    rows = list(csv.DictReader((out / "table.csv").read_text().splitlines()))
    assert len(rows) == 1 and rows[0]["object"] == "box" and rows[0]["size"] == "r2"
    assert int(float(rows[0]["units"])) > 10
    assert int(float(rows[0]["runs"])) == 2
    assert result.series["box/r2/rounds"].shape == (2,)
    assert (result.series["box/r2/rounds"] >= 1).all()
    assert (out / "table.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "cache" / "reach.h5").is_file()  # the reach set built once, kept for reuse
    assert main(["eval", "report", str(out)]) == 0
    text = (out / "REPORT.md").read_text()
    assert "| box (r2) |" in text and "Not run: tolerance" in text


def test_eval_report_on_an_empty_directory_is_a_one_line_error(tmp_path, capsys):
    assert main(["eval", "report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fgs: error:") and "no eval results" in err[0]


def test_unknown_experiment_is_refused(tmp_path):
    assert main(["eval", "nonsense", "-o", str(tmp_path)]) == 2


def test_eval_reuses_a_fingertips_artifact_only_of_its_own_seed(tmp_path):
    """The seed draws the cloud and the candidates: eval's cache of artifacts/<object>/<size>/
    must not hand seed 7's units to a run at seed 8."""
    import dataclasses

    from fgs.config import load_config
    from fgs.eval.pipeline import EvalPipeline

    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.06, 0.06, 0.1)).export(mesh)
    (tmp_path / "pipeline.yaml").write_text(f"objects:\n  box:\n    path: {mesh}\n")
    art = tmp_path / "artifacts" / "box" / "r2"
    art.mkdir(parents=True)
    cfg = load_config(tmp_path / "pipeline.yaml")
    assert main(["extract", "box", "--config", str(tmp_path / "pipeline.yaml"),
                 "--fingertip", "r2", "-o", str(art / "fingertips.h5")]) == 0
    radius = cfg.fingertips["r2"]
    same = EvalPipeline(cfg, tmp_path / "out")._cached_fingertips("box", "r2", radius)
    assert same is not None and same.n_units > 0
    other = dataclasses.replace(cfg, seed=cfg.seed + 1)
    assert EvalPipeline(other, tmp_path / "out")._cached_fingertips("box", "r2", radius) is None
