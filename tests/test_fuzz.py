"""Fuzzing the boundaries: object loaders, the configuration and the artifact readers.

Every generated input must end in one of two ways: accepted, and then what came out satisfies
the documented invariants (finite coordinates of the right shape, values within their bounds),
or refused with an :class:`FgsError` (one line, exit 2 or 3 on the command line) and no output
left behind. A traceback, an exit code other than 0/2/3, or corrupt data accepted fails the test.

``make test`` runs the ``quick`` profile; ``make fuzz`` the ``fuzz`` profile (see conftest.py).
"""

from __future__ import annotations

import dataclasses
import io
import math
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import count_case, run_cli
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fgs.artifacts import fingertips as fingertips_art
from fgs.artifacts import hierarchy as hierarchy_art
from fgs.artifacts import plans as plans_art
from fgs.config import PipelineConfig, load_config
from fgs.errors import ConfigError, FgsError, InputError
from fgs.objects.load import MAX_COORD, load_object

# --- objects ------------------------------------------------------------------------------

FLOATS = st.one_of(
    st.floats(-1.0, 1.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1e300, -1e300, float("nan"), float("inf"), 5e-324]),
)


def check_geometry(geom) -> None:
    """What load_object promises of everything it returns."""
    pts = geom.vertices if geom.is_mesh else geom.points
    assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) > 0
    assert np.isfinite(pts).all() and np.abs(pts).max() <= MAX_COORD
    if geom.is_mesh:
        assert geom.faces.min() >= 0 and geom.faces.max() < len(geom.vertices)
    if geom.normals is not None:
        assert geom.normals.shape == pts.shape
        np.testing.assert_allclose(np.linalg.norm(geom.normals, axis=1), 1.0, atol=1e-6)


def load_or_refuse(path: Path, target: str) -> None:
    count_case(target)
    try:
        geom = load_object(path)
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    check_geometry(geom)


npy_arrays = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int16, np.uint8, np.bool_,
                                np.complex64]),
               st.tuples(st.integers(0, 40), st.sampled_from([1, 2, 3, 4, 6])), elements=None),
    hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.sampled_from([3, 6])),
               elements=FLOATS),
    hnp.arrays(st.sampled_from(["U3", "S4", "f8,f8,f8"]), st.tuples(st.integers(1, 5),
               st.just(3))),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=5)),
)


@given(arr=npy_arrays, cut=st.one_of(st.none(), st.integers(0, 300)),
       flips=st.lists(st.tuples(st.integers(0, 200), st.integers(0, 255)), max_size=3))
def test_fuzz_npy(tmp_path, arr, cut, flips):
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    data = bytearray(buf.getvalue())
    for pos, byte in flips:
        if pos < len(data):
            data[pos] = byte
    if cut is not None:
        data = data[:cut]
    path = tmp_path / "cloud.npy"
    path.write_bytes(bytes(data))
    load_or_refuse(path, "npy")


@given(rows=st.lists(st.lists(st.one_of(FLOATS.map(repr), st.sampled_from(["x", "", "1e999",
                                                                           "--", "0x1"])),
                              min_size=0, max_size=7), max_size=20))
def test_fuzz_xyz(tmp_path, rows):
    path = tmp_path / "cloud.xyz"
    path.write_text("\n".join(" ".join(r) for r in rows))
    load_or_refuse(path, "xyz")


def _ply(points: np.ndarray, normals: bool, faces: np.ndarray | None, ascii_: bool) -> bytes:
    n = len(points)
    props = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals else [])
    head = ["ply", f"format {'ascii' if ascii_ else 'binary_little_endian'} 1.0",
            f"element vertex {n}", *[f"property double {p}" for p in props]]
    if faces is not None:
        head += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    head.append("end_header")
    cols = np.hstack([points, np.tile([0.0, 0.0, 1.0], (n, 1))]) if normals else points
    out = ("\n".join(head) + "\n").encode()
    if ascii_:
        body = "\n".join(" ".join(repr(float(v)) for v in row) for row in cols)
        if faces is not None:
            body += "\n" + "\n".join("3 " + " ".join(str(int(i)) for i in f) for f in faces)
        return out + body.encode() + b"\n"
    out += cols.astype("<f8").tobytes()
    if faces is not None:
        for f in faces:
            out += np.uint8(3).tobytes() + np.asarray(f, "<i4").tobytes()
    return out


@given(points=hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(3)), elements=FLOATS),
       normals=st.booleans(), ascii_=st.booleans(),
       faces=st.one_of(st.none(), hnp.arrays(np.int64, st.tuples(st.integers(1, 10), st.just(3)),
                                             elements=st.integers(-3, 40))),
       cut=st.one_of(st.none(), st.integers(0, 400)))
def test_fuzz_ply(tmp_path, points, normals, ascii_, faces, cut):
    data = _ply(points, normals, faces, ascii_)
    path = tmp_path / "object.ply"
    path.write_bytes(data if cut is None else data[:cut])
    load_or_refuse(path, "ply")


@given(vertices=hnp.arrays(np.float64, st.tuples(st.integers(0, 12), st.just(3)), elements=FLOATS),
       faces=st.lists(st.tuples(st.integers(-15, 15), st.integers(-15, 15), st.integers(-15, 15)),
                      max_size=10),
       junk=st.sampled_from(["", "f 1/1/1 2//2 3\n", "f a b c\n", "vn 0 0 1\n", "o thing\n"]))
def test_fuzz_obj(tmp_path, vertices, faces, junk):
    text = "".join(f"v {a!r} {b!r} {c!r}\n" for a, b, c in vertices)
    text += junk + "".join(f"f {a} {b} {c}\n" for a, b, c in faces)
    path = tmp_path / "mesh.obj"
    path.write_text(text)
    load_or_refuse(path, "obj")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "cloud.ply"
    import os

    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        load_object(fifo)


# --- configuration ------------------------------------------------------------------------

SECTIONS = {f.name: f.type for f in dataclasses.fields(PipelineConfig)}
SECTION_KEYS = {
    name: [f.name for f in dataclasses.fields(getattr(PipelineConfig(), name))]
    for name in ("extract", "hierarchy", "reach", "quality", "plan", "realize", "hold", "sensor",
                 "eval", "batch")
}
VALUES = st.one_of(
    FLOATS, st.integers(), st.integers(-(10**25), 10**25), st.booleans(), st.none(),
    st.text(max_size=8), st.lists(st.floats(), max_size=3),
    st.sampled_from([".inf", "-.inf", ".nan", "1e9", "1e300", "abc", "[1, 2]", "{a: 1}"]),
)


def check_config(cfg: PipelineConfig) -> None:
    """Every numeric field of every section is finite and within its declared bounds."""

    def walk(obj):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value)
                continue
            for v in value if isinstance(value, tuple) else (value,):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    continue
                assert math.isfinite(v), f.name
                m = f.metadata
                assert m.get("ge") is None or v >= m["ge"], f.name
                assert m.get("gt") is None or v > m["gt"], f.name
                assert m.get("le") is None or v <= m["le"], f.name
                assert m.get("lt") is None or v < m["lt"], f.name

    walk(cfg)


@given(section=st.sampled_from(sorted(SECTION_KEYS)), data=st.data())
def test_fuzz_set_overrides(section, data):
    key = data.draw(st.sampled_from(SECTION_KEYS[section] + ["nope"]))
    value = data.draw(VALUES)
    raw = value if isinstance(value, str) else yaml.safe_dump(value, default_flow_style=True)
    raw = raw.strip().removesuffix("...").strip()
    count_case("config --set")
    try:
        cfg = load_config(None, [f"{section}.{key}={raw}"])
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    check_config(cfg)


@given(doc=st.one_of(
    st.dictionaries(st.sampled_from(sorted(SECTION_KEYS)),
                    st.dictionaries(st.sampled_from(sum(SECTION_KEYS.values(), [])), VALUES,
                                    max_size=3), max_size=3),
    st.recursive(st.none() | st.integers() | st.text(max_size=3),
                 lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c,
                                                                     max_size=3), max_leaves=8)),
    raw=st.one_of(st.none(), st.binary(max_size=40), st.just("[" * 5000)))
def test_fuzz_config_file(tmp_path, doc, raw):
    path = tmp_path / "pipeline.yaml"
    if raw is None:
        path.write_text(yaml.safe_dump(doc))
    else:
        path.write_bytes(raw.encode() if isinstance(raw, str) else raw)
    count_case("config file")
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    check_config(cfg)


# --- artifacts ----------------------------------------------------------------------------

#: (how, is it certainly corrupting?) — some byte flips land in padding and change nothing.
MUTATIONS = ["delete", "string", "wrong_shape", "nan", "huge_index", "negative_index", "attr_json",
             "attr_version", "attr_missing", "flip"]
ROOT_ATTRS = ["config", "inputs", "object", "seed", "schema_version", "fgs_kind"]


def _datasets(path: Path) -> list[str]:
    names: list[str] = []
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    return names


OPTIONAL_DATASETS = ("cloud/scan_border", "units/scan_border", "candidates/support_mode")


def mutate(src: Path, dst: Path, how: str, target: str, attr: str, data) -> bool:
    """Write a damaged copy of ``src``; returns whether the damage must be refused."""
    shutil.copyfile(src, dst)
    if how == "flip":
        raw = bytearray(dst.read_bytes())
        for _ in range(data.draw(st.integers(1, 8))):
            pos = data.draw(st.integers(0, len(raw) - 1))
            raw[pos] ^= data.draw(st.integers(1, 255))
        dst.write_bytes(bytes(raw))
        return False
    with h5py.File(dst, "r+") as f:
        if how.startswith("attr"):
            if how == "attr_missing":
                if attr in f.attrs:
                    del f.attrs[attr]
                return attr in ("schema_version", "fgs_kind")
            f.attrs[attr] = {"attr_json": "{not json", "attr_version": "abc"}[how] \
                if attr not in ("schema_version",) else data.draw(st.sampled_from(
                    ["abc", 1.5, np.array([1, 2])]))
            return True
        ds = f[target]
        shape, dtype = ds.shape, ds.dtype
        if how == "delete":
            del f[target]
            # datasets added after their schema version: an older file lacks them, validly
            return target not in OPTIONAL_DATASETS
        if how in ("nan", "huge_index", "negative_index"):
            if ds.size == 0 or dtype.kind not in "fi":
                return False
            arr = ds[()]
            if how == "nan":
                if dtype.kind != "f":
                    return False
                arr.flat[data.draw(st.integers(0, arr.size - 1))] = np.nan
                ds[...] = arr
                # local_points / local_normals: NaN documents "unknown" (plans.py)
                return target.endswith(("points", "normals", "positions", "palm2obj",
                                        "contacts", "joints", "centroid")) and \
                    "/local_" not in target
            big = min(10**9, np.iinfo(dtype).max) if dtype.kind == "i" else 1e9
            arr.flat[data.draw(st.integers(0, arr.size - 1))] = big if how == "huge_index" else -5
            ds[...] = arr
            return dtype.kind == "i" and target.rsplit("/", 1)[-1] in (
                "members", "children", "neighbours", "units", "index", "candidate", "reason")
        del f[target]
        if how == "string":
            f[target] = "not an array"
        else:
            f[target] = np.zeros(tuple(s + 1 for s in shape) + (2,), dtype=dtype if dtype.kind in
                                 "fiub" else np.float64)
        return True


def _reader(kind: str):
    return {"fingertips": fingertips_art.read,
            "hierarchy": lambda p: (hierarchy_art.read(p), hierarchy_art.read_cloud(p)),
            "plans": plans_art.read}[kind]


@pytest.mark.parametrize("kind", ["fingertips", "hierarchy", "plans"])
@given(data=st.data())
def test_fuzz_artifact_readers(tmp_path, tiny_pipeline, kind, data):
    src = tiny_pipeline / f"{kind}.h5"
    how = data.draw(st.sampled_from(MUTATIONS))
    target = data.draw(st.sampled_from(_datasets(src)))
    attr = data.draw(st.sampled_from(ROOT_ATTRS))
    bad = tmp_path / f"bad_{kind}.h5"
    must_refuse = mutate(src, bad, how, target, attr, data)
    count_case(f"artifact {kind}")
    try:
        _reader(kind)(bad)
    except FgsError as exc:
        assert "\n" not in str(exc)
        return
    assert not must_refuse, (how, target, attr)


@given(data=st.data())
def test_fuzz_cli_on_damaged_inputs(tmp_path, tiny_pipeline, capsys, data):
    """The commands themselves: exit 0, 2 or 3 only; on a refusal nothing is left behind."""
    kind = data.draw(st.sampled_from(["fingertips", "hierarchy"]))
    src = tiny_pipeline / f"{kind}.h5"
    how = data.draw(st.sampled_from(MUTATIONS))
    target = data.draw(st.sampled_from(_datasets(src)))
    attr = data.draw(st.sampled_from(ROOT_ATTRS))
    work = Path(tempfile.mkdtemp(dir=tmp_path))
    bad = work / f"{kind}.h5"
    must_refuse = mutate(src, bad, how, target, attr, data)
    out = work / "out.h5"
    args = (["hierarchy", bad, "-o", out] if kind == "fingertips"
            else ["inspect", bad, "--json"])
    count_case("cli")
    code, _, err = run_cli(args, capsys)
    assert code in (0, 2, 3), err
    if code != 0:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("fgs: error: "), err
        assert not out.exists() and not list(work.glob(".out.h5*"))
    else:
        assert not must_refuse or kind == "hierarchy", (how, target, attr)
