"""``fgs realize``: object resolution (mesh identity), and the command end to end."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import trimesh

from fgs.artifacts.core import file_sha256
from fgs.config import load_config
from fgs.errors import InputError
from fgs.realize.pipeline import load_mesh, resolve_mesh


@pytest.fixture
def meshes(tmp_path):
    a = tmp_path / "box.stl"
    b = tmp_path / "other.stl"
    trimesh.creation.box((0.06, 0.19, 0.03)).export(a)
    trimesh.creation.box((0.05, 0.19, 0.03)).export(b)
    return a, b


def _planned(path):
    return {"name": "box", "path": str(path), "sha256": file_sha256(path), "scale": 1.0}


def test_object_found_from_the_plans_provenance(meshes):
    a, _ = meshes
    src = resolve_mesh(load_config(), _planned(a), None, None)
    assert src.path == a and src.name == "box"
    assert load_mesh(src).is_mesh


def test_a_copy_of_the_planned_mesh_is_accepted(meshes, tmp_path):
    a, _ = meshes
    copy = tmp_path / "copy.stl"
    shutil.copy(a, copy)
    assert resolve_mesh(load_config(), _planned(a), None, copy).path == copy.resolve()


def test_mismatched_mesh_is_refused(meshes):
    a, b = meshes
    with pytest.raises(InputError, match="is not the planned object box") as info:
        resolve_mesh(load_config(), _planned(a), None, b)
    assert "\n" not in str(info.value)


def test_mismatched_catalogue_object_is_refused(meshes):
    a, _ = meshes
    cfg = load_config()
    if not cfg.resolve(cfg.objects["milk_box"].path).is_file():
        pytest.skip("demo object milk_box not fetched")
    with pytest.raises(InputError, match="is not the planned object"):
        resolve_mesh(cfg, _planned(a), "milk_box", None)


def test_missing_planned_file_and_cloud_are_refused(meshes, tmp_path):
    a, _ = meshes
    planned = _planned(a)
    planned["path"] = str(tmp_path / "gone.stl")
    with pytest.raises(InputError, match="missing"):
        resolve_mesh(load_config(), planned, None, None)
    cloud = tmp_path / "cloud.xyz"
    np.savetxt(cloud, np.random.default_rng(0).normal(size=(50, 3)))
    src = resolve_mesh(load_config(), {"name": "c", "path": str(cloud)}, None, None)
    with pytest.raises(InputError, match="point cloud"):
        load_mesh(src)
