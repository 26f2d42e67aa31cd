"""pipeline.yaml loading: defaults, overrides, and one-line rejection of bad keys and values."""

from __future__ import annotations

from pathlib import Path

import pytest

from fgs.config import PROJECT_ROOT, load_config
from fgs.configtypes import field_docs, to_dict
from fgs.errors import ConfigError
from fgs.extract.config import ExtractConfig


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "pipeline.yaml"
    p.write_text(text)
    return p


def test_project_config_loads_with_paper_defaults():
    cfg = load_config(PROJECT_ROOT / "pipeline.yaml")
    assert cfg.fingertips == {"r1": 0.0115, "r2": 0.024}
    assert cfg.hierarchy.levels == 4 and cfg.hierarchy.top_size == 20
    assert cfg.plan.maxiter == 100 and cfg.plan.beta == pytest.approx(0.4)
    assert cfg.quality.friction == pytest.approx(0.5) and cfg.quality.cone_edges == 8
    assert set(cfg.objects) == {"bunny", "plane", "waschmittel", "cup", "spoon", "milk_box"}
    assert cfg.resolve("data").is_absolute()


def test_empty_file_gives_defaults(tmp_path):
    cfg = load_config(write(tmp_path, ""))
    assert cfg.seed == 7 and cfg.extract == ExtractConfig()
    assert Path(cfg.base_dir) == tmp_path.resolve()


def test_unknown_key_names_its_path(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key extract\.planarity"):
        load_config(write(tmp_path, "extract:\n  planarity: 0.1\n"))


def test_a_key_given_twice_names_its_path_and_lines(tmp_path):
    """PyYAML keeps the last of two equal keys silently; the loader refuses them, nested or
    at the top, and the project's own file has none."""
    with pytest.raises(ConfigError, match=r"plan\.lockstep \(lines 3 and 4\) is given twice"):
        load_config(write(tmp_path, "plan:\n  runs: 3\n  lockstep: 10\n  lockstep: 20\n"))
    with pytest.raises(ConfigError, match=r"seed \(lines 1 and 2\) is given twice"):
        load_config(write(tmp_path, "seed: 1\nseed: 2\n"))
    assert load_config(write(tmp_path, "plan:\n  runs: 3\nrealize:\n  open_steps: 3\n")
                       ).plan.runs == 3
    load_config(PROJECT_ROOT / "pipeline.yaml")


def test_unknown_section(tmp_path):
    with pytest.raises(ConfigError, match="unknown key extrakt"):
        load_config(write(tmp_path, "extrakt: {}\n"))


def test_out_of_range_value_names_key_and_bound(tmp_path):
    with pytest.raises(ConfigError, match=r"hierarchy\.levels = 0 is out of range \(expected >= 1\)"):
        load_config(write(tmp_path, "hierarchy:\n  levels: 0\n"))


def test_wrong_type(tmp_path):
    with pytest.raises(ConfigError, match=r"plan\.maxiter must be an integer"):
        load_config(write(tmp_path, "plan:\n  maxiter: lots\n"))


def test_choices(tmp_path):
    with pytest.raises(ConfigError, match=r"plan\.method = 'greedy' is not one of"):
        load_config(write(tmp_path, "plan:\n  method: greedy\n"))


def test_nested_object_entry(tmp_path):
    cfg = load_config(write(tmp_path, "objects:\n  thing:\n    path: a.stl\n    scale: 0.001\n"))
    assert cfg.objects["thing"].scale == pytest.approx(0.001)
    with pytest.raises(ConfigError, match=r"objects\.thing\.scale"):
        load_config(write(tmp_path, "objects:\n  thing:\n    path: a.stl\n    scale: -1\n"))
    with pytest.raises(ConfigError, match=r"missing required key objects\.thing\.path"):
        load_config(write(tmp_path, "objects:\n  thing: {}\n"))


def test_overrides_are_validated_like_the_file(tmp_path):
    p = write(tmp_path, "")
    cfg = load_config(p, ["plan.maxiter=5", "extract.support=false", "fingertips.r3=0.01"])
    assert cfg.plan.maxiter == 5 and cfg.extract.support is False
    assert cfg.fingertips["r3"] == pytest.approx(0.01)
    with pytest.raises(ConfigError, match=r"plan\.maxiter = -5 is out of range"):
        load_config(p, ["plan.maxiter=-5"])
    with pytest.raises(ConfigError, match="expected section.key=value"):
        load_config(p, ["plan.maxiter"])


def test_cross_field_validation(tmp_path):
    with pytest.raises(ConfigError, match="extract.fingertip = 'r9' is not a key of fingertips"):
        load_config(write(tmp_path, "extract:\n  fingertip: r9\n"))


def test_invalid_yaml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(write(tmp_path, "extract: [unclosed\n"))
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")


def test_fingertip_radius_by_name_or_metres(tmp_path):
    cfg = load_config(write(tmp_path, ""))
    assert cfg.fingertip_radius("r2") == ("r2", pytest.approx(0.024))
    assert cfg.fingertip_radius("0.01")[1] == pytest.approx(0.01)
    assert cfg.fingertip_radius(None)[0] == "r1"
    with pytest.raises(ConfigError, match="neither a known size"):
        cfg.fingertip_radius("big")


def test_every_field_of_every_section_is_documented():
    cfg = load_config(PROJECT_ROOT / "pipeline.yaml")
    for name, section in to_dict(cfg).items():
        if isinstance(section, dict) and name not in ("objects", "fingertips"):
            cls = type(getattr(cfg, name))
            docs = field_docs(cls)
            assert all(docs.values()), f"{name}: undocumented fields {[k for k, v in docs.items() if not v]}"


def test_the_packaged_default_is_the_project_config():
    # stages/pipeline.yaml ships the defaults inside the package; in a clone it is a link to
    # ./pipeline.yaml, so the two can never differ (an editor that writes through a copy breaks it)
    packaged = Path(__file__).resolve().parents[1] / "stages" / "pipeline.yaml"
    top = PROJECT_ROOT / "pipeline.yaml"
    if not (packaged.exists() and top.exists()):
        pytest.skip("not a clone")
    assert packaged.is_symlink()
    assert packaged.read_bytes() == top.read_bytes()
