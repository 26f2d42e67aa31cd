"""Artifact core: atomic writes, provenance round trip, kind/version/staleness refusal."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from fgs.artifacts.core import (
    InputRef,
    Provenance,
    open_artifact,
    peek_kind,
    read_array,
    write_array,
    write_artifact,
)
from fgs.errors import ArtifactError, InputError


def _fill(f: h5py.File) -> None:
    write_array(f, "x", np.arange(10.0), unit="m")


def test_round_trip_provenance(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text("hello")
    prov = Provenance(stage="extract", config={"a": 1}, seed=3, inputs=(InputRef.of("object", src),),
                      object={"name": "thing"})
    out = write_artifact(tmp_path / "a.h5", "fingertips", 1, prov, _fill)
    assert peek_kind(out) == ("fingertips", 1)
    with open_artifact(out, "fingertips", (1,)) as (f, p):
        assert np.array_equal(read_array(f, "x"), np.arange(10.0))
        assert p.stage == "extract" and p.seed == 3 and p.config == {"a": 1}
        assert p.object == {"name": "thing"} and p.input("object").path == str(src.resolve())


def test_interrupted_write_leaves_nothing(tmp_path):
    def boom(f):
        write_array(f, "x", np.zeros(3))
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_artifact(tmp_path / "a.h5", "fingertips", 1, Provenance(stage="extract"), boom)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_rewrite_keeps_the_old_file(tmp_path):
    out = write_artifact(tmp_path / "a.h5", "fingertips", 1, Provenance(stage="extract"), _fill)

    def boom(f):
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_artifact(out, "fingertips", 1, Provenance(stage="extract"), boom)
    with open_artifact(out, "fingertips", (1,)) as (f, _):
        assert len(read_array(f, "x")) == 10
    assert [p.name for p in tmp_path.iterdir()] == ["a.h5"]


def test_wrong_kind_and_version_are_refused(tmp_path):
    out = write_artifact(tmp_path / "a.h5", "hierarchy", 2, Provenance(stage="hierarchy"), _fill)
    with pytest.raises(ArtifactError, match="is a 'hierarchy' artifact, expected a 'reach' artifact"):
        with open_artifact(out, "reach", (1,)):
            pass
    with pytest.raises(ArtifactError, match="schema version 2"):
        with open_artifact(out, "hierarchy", (1,)):
            pass


def test_stale_input_is_refused(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text("v1")
    out = write_artifact(tmp_path / "a.h5", "hierarchy", 1,
                         Provenance(stage="hierarchy", inputs=(InputRef.of("fingertips", src),)), _fill)
    src.write_text("v2")
    with pytest.raises(ArtifactError, match="is stale: its input fingertips"):
        with open_artifact(out, "hierarchy", (1,)):
            pass
    with open_artifact(out, "hierarchy", (1,), check_fresh=False):
        pass
    src.unlink()  # a moved-away input cannot be checked and is not an error
    with open_artifact(out, "hierarchy", (1,)):
        pass


def test_non_artifacts(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        peek_kind(tmp_path / "missing.h5")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(ArtifactError, match="not an HDF5 file"):
        peek_kind(junk)
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = 1
    with pytest.raises(ArtifactError, match="not an fgs artifact"):
        peek_kind(plain)


def test_artifact_permissions_follow_the_umask(tmp_path):
    import os

    out = write_artifact(tmp_path / "a.h5", "fingertips", 1, Provenance(stage="extract"), _fill)
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
