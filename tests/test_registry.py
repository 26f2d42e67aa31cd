"""The stage registry: the table, the freshness rule, URDF objects, batch object expansion."""

from __future__ import annotations

import shutil

import pytest
import trimesh

from fgs.artifacts import KIND_MODULES
from fgs.batch.objects import expand_objects
from fgs.config import load_config
from fgs.errors import InputError
from fgs.objects.catalogue import resolve_object
from fgs.objects.urdf import urdf_mesh
from fgs.registry import STAGES, consumers, get, is_fresh, producer, run_extract


def test_the_table_is_a_pipeline():
    orders = [s.order for s in STAGES]
    assert orders == sorted(orders) and len(set(orders)) == len(orders)
    names = [s.name for s in STAGES]
    assert names == ["extract", "hierarchy", "reach", "plan", "realize"]
    for s in STAGES:
        assert s.output in KIND_MODULES and s.filename == f"{s.output}.h5"
        for kind in s.inputs:
            made = producer(kind)
            # every artifact a stage reads is written by an earlier stage; the rest are sources
            assert kind in ("object", "hand") or (made is not None and made.order < s.order)
    assert [s.name for s in consumers("reach")] == ["plan"]
    assert producer("scan") is None and get("plan").sections == ("plan", "quality")


@pytest.fixture()
def box(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.08, 0.06, 0.05)).export(path)
    return path


def test_is_fresh_follows_config_inputs_and_content(tmp_path, box):
    cfg = load_config()
    out = tmp_path / "ft.h5"
    assert not is_fresh("extract", cfg, out, {"object": box}, fingertip="r1")
    ran = run_extract(cfg, str(box), out, "r1")
    assert ran.path == out and ran.record.n_units > 0
    assert is_fresh("extract", cfg, out, {"object": box}, fingertip="r1")
    assert not is_fresh("extract", cfg, out, {"object": box}, fingertip="r2")
    changed = load_config(None, ["extract.normals_k=21"])
    assert not is_fresh("extract", changed, out, {"object": box}, fingertip="r1")
    other = tmp_path / "other.stl"
    shutil.copy(box, other)
    assert not is_fresh("extract", cfg, out, {"object": other}, fingertip="r1")
    trimesh.creation.box((0.08, 0.06, 0.06)).export(box)  # the input's content changed
    assert not is_fresh("extract", cfg, out, {"object": box}, fingertip="r1")
    out.write_bytes(b"not hdf5")
    assert not is_fresh("extract", cfg, out, {"object": box}, fingertip="r1")


def _urdf(path, mesh="m.obj", scale="0.015 0.015 0.015"):
    path.write_text(f'<robot name="r"><link name="l"><visual><geometry><mesh filename="{mesh}" '
                    f'scale="{scale}"/></geometry></visual></link></robot>')
    return path


def test_urdf_mesh_and_scale(tmp_path):
    trimesh.creation.icosphere(radius=2.0).export(tmp_path / "m.obj")
    mesh, scale = urdf_mesh(_urdf(tmp_path / "a.urdf"))
    assert mesh == (tmp_path / "m.obj").resolve() and scale == pytest.approx(0.015)
    src = resolve_object(load_config(), tmp_path / "a.urdf")
    assert src.name == "a" and src.path == mesh and src.scale == pytest.approx(0.015)
    assert urdf_mesh(_urdf(tmp_path / "b.urdf", scale="0.5"))[1] == 0.5
    for bad, why in [(_urdf(tmp_path / "c.urdf", scale="1 2 1"), "not uniform"),
                     (_urdf(tmp_path / "d.urdf", mesh="gone.obj"), "does not exist"),
                     (_urdf(tmp_path / "e.urdf", mesh="package://x/m.obj"), "relative"),
                     (_urdf(tmp_path / "f.urdf", scale="a b c"), "positive numbers")]:
        with pytest.raises(InputError, match=why):
            urdf_mesh(bad)
    (tmp_path / "g.urdf").write_text("<robot")
    with pytest.raises(InputError, match="not a readable URDF"):
        urdf_mesh(tmp_path / "g.urdf")


def test_expand_objects_dirs_globs_and_names(tmp_path):
    cfg = load_config()
    for d in ("x", "y"):
        (tmp_path / d).mkdir()
        trimesh.creation.icosphere().export(tmp_path / d / "m.obj")
    _urdf(tmp_path / "x" / "m.urdf")  # names x/m.obj: the mesh is taken through the URDF only
    (tmp_path / "y" / "notes.txt.bak").write_text("not an object")
    got = expand_objects(cfg, ["bunny", str(tmp_path), str(tmp_path / "y" / "*.obj"), "nothing.ply"])
    assert [o.name for o in got] == ["bunny", "m", "y_m", "nothing"]
    assert got[1].spec.endswith("x/m.urdf") and got[2].spec.endswith("y/m.obj")
    assert got[3].spec == "nothing.ply"  # kept, so that running it reports the error
    # y/m.obj came twice (the directory, the glob) and is one object


def test_eval_resolves_a_relative_hand_path_like_the_commands(tmp_path, monkeypatch):
    from fgs.config import PROJECT_ROOT
    from fgs.eval.pipeline import EvalPipeline

    (tmp_path / "hands").mkdir()
    shutil.copy(PROJECT_ROOT / "data" / "hands" / "barrett_bh8_282.yaml", tmp_path / "hands" / "b.yaml")
    (tmp_path / "pipeline.yaml").write_text("reach:\n  hand: hands/b.yaml\n")
    cfg = load_config(tmp_path / "pipeline.yaml")
    monkeypatch.chdir(PROJECT_ROOT)  # not the config's directory
    assert EvalPipeline(cfg, tmp_path / "out").hand().name == "barrett_bh8_282"
