"""The fin config loads into validated dataclasses; every bad key is named in the error."""

import copy

import pytest
import yaml

from flutter_sim.config import (
    ConfigError,
    config_digest,
    fin_config_from_mapping,
    load_fin_config,
)


@pytest.fixture(scope="module")
def raw(default_config_path):
    return yaml.safe_load(default_config_path.read_text())


def test_default_config_loads_the_reconstructed_planform(default_config_path):
    cfg = load_fin_config(default_config_path)
    # shared/reference/fin_planform.yaml: the reconstruction of the paper's Fig. 2
    assert cfg.planform.root_chord_m == 0.156
    assert cfg.planform.tip_chord_m == 0.078
    assert cfg.planform.span_m == 0.150
    assert cfg.support.kind == "point" and cfg.support.hinge_x_m == 0.078
    # nu = E / 2G - 1 with the paper's E = 72.4 GPa, G = 26.2 GPa
    assert cfg.material.nu == pytest.approx(72.4 / (2 * 26.2) - 1, rel=1e-12)
    assert cfg.hinge.k_alpha_nm_per_rad == 120.0
    assert set(cfg.sensors) == {"leading_edge", "trailing_edge"}


@pytest.mark.parametrize(
    "path, value, words",
    [
        (("planform", "span_m"), -0.1, "planform.span_m: -0.1 is below"),
        (("mesh", "chordwise_elements"), 2.5, "mesh.chordwise_elements: expected a whole number"),
        (("support", "kind"), "welded", "support.kind: 'welded' is not one of"),
        (("aero", "mach"), 1.2, "aero.mach: 1.2 is above"),
        (("aero", "reflection_plane"), "yes", "aero.reflection_plane: expected true or false"),
        (("material", "density_kg_m3"), float("nan"), "material.density_kg_m3: nan is not finite"),
        (("hinge", "k_alpha_nm_per_rad"), "120", "hinge.k_alpha_nm_per_rad: expected a number"),
        (("sensors", "leading_edge", "x_m"), 0.0, "sensors.leading_edge.x_m: 0.0 is off the planform"),
        (("aero", "reduced_frequencies"), [0.0, 0.2, 0.1], "aero.reduced_frequencies"),
        (("mesh", "spanwise_grading"), 0.5, "mesh.spanwise_grading: 0.5 is below"),
        (("mesh", "chordwise_grading"), "shaft", "mesh.chordwise_grading: expected a number"),
        (("mesh", "chordwise_grading"), 2.0, "mesh.chordwise_grading: 2.0 grades towards the shaft"),
    ],
)
def test_bad_values_are_named(raw, path, value, words):
    data = copy.deepcopy(raw)
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as err:
        fin_config_from_mapping(data)
    assert words in str(err.value)


def test_mesh_grading_defaults_to_uniform_and_needs_a_segment_support(raw):
    # files written before the grading keys existed still load, as the uniform mesh
    data = copy.deepcopy(raw)
    del data["mesh"]["spanwise_grading"], data["mesh"]["chordwise_grading"]
    cfg = fin_config_from_mapping(data)
    assert cfg.mesh.spanwise_grading == 1.0 and cfg.mesh.chordwise_grading == 1.0
    data["support"]["kind"] = "segment"
    data["mesh"]["chordwise_grading"] = 2
    assert fin_config_from_mapping(data).mesh.chordwise_grading == 2.0
    data["mesh"]["chordwise_elements"] = 2  # three intervals: LE..shaft, shaft, shaft..TE
    with pytest.raises(ConfigError, match=r"mesh\.chordwise_elements: 2 is too few"):
        fin_config_from_mapping(data)


def test_missing_and_unknown_keys_are_named(raw):
    data = copy.deepcopy(raw)
    del data["thickness"]["tip_m"]
    with pytest.raises(ConfigError, match=r"thickness\.tip_m: missing"):
        fin_config_from_mapping(data)
    data = copy.deepcopy(raw)
    data["mesh"]["element_order"] = 2
    with pytest.raises(ConfigError, match=r"mesh\.element_order: unknown key"):
        fin_config_from_mapping(data)


def test_yaml_exponent_without_sign_gets_a_hint(raw):
    data = copy.deepcopy(raw)
    data["material"]["youngs_modulus_pa"] = "72.4e9"  # what YAML 1.1 makes of 72.4e9
    with pytest.raises(ConfigError, match=r"write 1\.5e\+9"):
        fin_config_from_mapping(data)


def test_replace_and_digest_track_every_change(default_config_path):
    cfg = load_fin_config(default_config_path)
    changed = cfg.replace(**{"hinge.k_alpha_nm_per_rad": 0.0})
    assert changed.hinge.k_alpha_nm_per_rad == 0.0
    assert cfg.hinge.k_alpha_nm_per_rad == 120.0  # frozen original untouched
    assert config_digest(cfg) == config_digest(load_fin_config(default_config_path))
    assert config_digest(changed) != config_digest(cfg)
    with pytest.raises(ConfigError, match="hinge.k_alfa: unknown key"):
        cfg.replace(**{"hinge.k_alfa": 1.0})


def test_unreadable_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml"):
        load_fin_config(tmp_path / "nope.yaml")


def test_default_config_is_found_in_an_ament_prefix(tmp_path, monkeypatch):
    """A colcon install puts fin.yaml under <prefix>/share/flutter_sim/config/."""
    import flutter_sim.config as config_module

    share = tmp_path / "share" / "flutter_sim" / "config"
    share.mkdir(parents=True)
    (share / "fin.yaml").write_text("planform: {}\n")
    # pretend the source tree is not there (an installed package)
    monkeypatch.setattr(config_module, "__file__", str(tmp_path / "site" / "flutter_sim" / "config" / "__init__.py"))
    monkeypatch.setattr("sys.prefix", str(tmp_path / "elsewhere"))
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert config_module.default_fin_config_path() == share / "fin.yaml"
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nothing"))
    with pytest.raises(ConfigError, match="cannot find the default config/fin.yaml"):
        config_module.default_fin_config_path()
