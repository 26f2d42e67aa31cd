"""fgs hierarchy on the command line: artifact contents, provenance, refusals, recordings."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import assert_one_line_error
from conftest import run_cli as run

from fgs.artifacts import fingertips, hierarchy


def test_hierarchy_artifact(tmp_path, box_fingertips, capsys):
    mesh, ft = box_fingertips
    out = tmp_path / "h.h5"
    code, stdout, err = run(["hierarchy", str(ft), "-o", str(out)], capsys)
    assert code == 0, err
    h, prov = hierarchy.read(out)
    space, ft_prov = fingertips.read(ft)
    assert h.n_units == space.n_units and h.level_sizes[-1] == 20
    np.testing.assert_array_equal(h.levels[0].positions, space.unit_positions)
    pts, nrm = hierarchy.read_cloud(out)
    np.testing.assert_array_equal(pts, space.points)
    np.testing.assert_array_equal(nrm, space.normals)
    assert hierarchy.fingertip_radius(out) == pytest.approx(space.radius)
    assert prov.input("fingertips").path == str(ft.resolve())
    assert prov.object == ft_prov.object and prov.object["path"] == str(mesh.resolve())
    assert h.linkage.shape == (h.n_units - 1, 4)
    code, stdout, _ = run(["inspect", str(out), "--json"], capsys)
    info = json.loads(stdout)
    assert info["kind"] == "hierarchy" and info["level_sizes"] == list(h.level_sizes)


def test_hierarchy_is_deterministic(tmp_path, box_fingertips, capsys):
    _, ft = box_fingertips
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert run(["hierarchy", str(ft), "-o", str(a)], capsys)[0] == 0
    assert run(["hierarchy", str(ft), "-o", str(b)], capsys)[0] == 0
    ha, hb = hierarchy.read(a)[0], hierarchy.read(b)[0]
    for la, lb in zip(ha.levels, hb.levels, strict=True):
        assert np.array_equal(la.neighbours, lb.neighbours)
        assert np.array_equal(la.positions, lb.positions)


def test_config_levels_and_top_size(tmp_path, box_fingertips, capsys):
    _, ft = box_fingertips
    out = tmp_path / "h.h5"
    code, _, err = run(["hierarchy", str(ft), "-o", str(out), "--set", "hierarchy.levels=3",
                        "--set", "hierarchy.top_size=8"], capsys)
    assert code == 0, err
    assert hierarchy.summary(out)["level_sizes"][-1] == 8
    assert len(hierarchy.summary(out)["level_sizes"]) == 3



def test_refuses_wrong_kind(tmp_path, box_fingertips, capsys):
    _, ft = box_fingertips
    h = tmp_path / "h.h5"
    assert run(["hierarchy", str(ft), "-o", str(h)], capsys)[0] == 0
    out = tmp_path / "h2.h5"
    code, _, err = run(["hierarchy", str(h), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "expected a 'fingertips' artifact")


def test_refuses_missing_and_non_hdf5(tmp_path, capsys):
    out = tmp_path / "h.h5"
    code, _, err = run(["hierarchy", str(tmp_path / "none.h5"), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "does not exist")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    code, _, err = run(["hierarchy", str(junk), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "not an HDF5 file")


def test_refuses_stale_fingertips(tmp_path, capsys):
    mesh = tmp_path / "box.stl"
    trimesh.creation.box((0.1, 0.1, 0.1)).export(mesh)
    ft = tmp_path / "ft.h5"
    assert run(["extract", str(mesh), "-o", str(ft)], capsys)[0] == 0
    trimesh.creation.box((0.1, 0.1, 0.12)).export(mesh)  # the object changed since
    out = tmp_path / "h.h5"
    code, _, err = run(["hierarchy", str(ft), "-o", str(out)], capsys)
    assert_one_line_error(code, err, out, "stale")


def test_recordings_are_written_and_load(tmp_path, box_fingertips, capsys):
    mesh, _ = box_fingertips
    ft, h = tmp_path / "ft.h5", tmp_path / "h.h5"
    ft_rrd, h_rrd = tmp_path / "ft.rrd", tmp_path / "h.rrd"
    assert run(["extract", str(mesh), "-o", str(ft), "--record", str(ft_rrd)], capsys)[0] == 0
    assert run(["hierarchy", str(ft), "-o", str(h), "--record", str(h_rrd)], capsys)[0] == 0
    from rerun.chunk import RrdReader

    for path, needles in ((ft_rrd, ("/object/units/points", "/object/rejected/support")),
                          (h_rrd, ("/hierarchy/representatives", "/hierarchy/members",
                                   "rows=4 static=False timelines=['level'"))):
        assert path.stat().st_size > 10_000
        summary = RrdReader(path).store().summary()
        for needle in needles:
            assert needle in summary, (path, needle)
