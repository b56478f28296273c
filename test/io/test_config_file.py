"""Params files: the packaged defaults equal PARAMETERS, rcl-like merging, overrides, errors."""

import pytest

from skirt_ros.core.config import ConfigError, DEFAULTS, SimConfig
from skirt_ros.core.rheology import PAPER_OILS
from skirt_ros.io.config_file import (
    apply_overrides, default_config_dir, load_oils, load_params, load_sim_config)


def test_packaged_skirt_yaml_equals_the_parameters_defaults():
    flat = load_params()
    assert set(flat) == set(DEFAULTS)
    for key, default in DEFAULTS.items():
        assert flat[key] == default, key
        assert type(flat[key]) is type(default), key   # e.g. 1000.0 stays a float


def test_packaged_oils_yaml_equals_the_papers_table_1():
    oils = load_oils()
    assert {name: oils[name] for name in PAPER_OILS} == PAPER_OILS
    assert (default_config_dir() / 'oils.yaml').is_file()


def test_packaged_config_loads_to_the_default_sim_config():
    assert load_sim_config() == SimConfig.from_flat({})


def test_node_section_is_merged_over_the_shared_section(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    engine: {speed_rpm: 1000.0, bore_m: 0.09}\n'
        '/skirt_solver:\n  ros__parameters:\n    engine: {speed_rpm: 3000.0}\n'
        '    piston: {profile: {rise_m: 1.0e-5}}\n'
        'virtual_engine:\n  ros__parameters:\n    resolution_deg: 0.5\n')
    flat = load_params(path)
    assert flat == {'engine.speed_rpm': 3000.0, 'engine.bore_m': 0.09,
                    'piston.profile.rise_m': 1e-5}
    assert load_params(path, 'virtual_engine') == {'engine.speed_rpm': 1000.0,
                                                   'engine.bore_m': 0.09,
                                                   'resolution_deg': 0.5}


def test_exponents_without_a_decimal_point_are_floats_as_in_rcl(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('skirt_solver:\n  ros__parameters:\n    piston: {radial_clearance_m: 2e-5}\n')
    assert load_params(path) == {'piston.radial_clearance_m': 2e-5}


def test_overrides_are_yaml_typed_and_validated():
    flat = apply_overrides(load_params(), ['piston.radial_clearance_m=2e-5', 'oil.name=SAE-50',
                                           'elastic.enabled=true', 'grid.n_axial=40'])
    cfg = SimConfig.from_flat(flat)
    assert cfg.piston.radial_clearance_m == 2e-5
    assert cfg.oil.name == 'SAE-50' and cfg.elastic.enabled is True and cfg.grid.n_axial == 40
    with pytest.raises(ConfigError, match='piston.radial_clearance_m = -1e-05: must be in'):
        load_sim_config(overrides=['piston.radial_clearance_m=-1e-5'])


@pytest.mark.parametrize('override, message', [
    ('piston.radial_clearence_m=2e-5', "did you mean 'piston.radial_clearance_m'"),
    ('piston.radial_clearance_m', 'expected key=value'),
    ('=3', 'expected key=value'),
    ('oil.name=[unclosed', 'not valid YAML'),
])
def test_bad_overrides_are_refused(override, message):
    with pytest.raises(ConfigError, match=message):
        apply_overrides({}, [override])


def test_missing_file_and_malformed_yaml_name_the_file_and_line(tmp_path):
    with pytest.raises(ConfigError, match='nope.yaml: configuration file not found'):
        load_params(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('skirt_solver:\n  ros__parameters:\n    grid: {n_axial: 30\n    x: [\n')
    with pytest.raises(ConfigError, match=r'bad.yaml:\d+: malformed YAML'):
        load_params(bad)
    no_params = tmp_path / 'np.yaml'
    no_params.write_text('skirt_solver:\n  grid: 3\n')
    with pytest.raises(ConfigError, match="section 'skirt_solver' needs a ros__parameters"):
        load_params(no_params)


def test_bad_oils_file_is_refused(tmp_path):
    path = tmp_path / 'oils.yaml'
    path.write_text('X: {density_kg_m3: 800.0, vogel_a0_cst: 0.05}\n')
    with pytest.raises(ConfigError, match="oil 'X' must have exactly the numbers"):
        load_oils(path)


def test_custom_oils_file_sets_the_oil_choices(tmp_path):
    oils = tmp_path / 'oils.yaml'
    oils.write_text('MY-OIL: {density_kg_m3: 870.0, vogel_a0_cst: 0.03, vogel_theta1_c: 1300.0,'
                    ' vogel_theta2_c: 120.0}\n')
    cfg = load_sim_config(overrides=['oil.name=MY-OIL'], oils_path=oils)
    assert cfg.oil.vogel.density_kg_m3 == 870.0
    with pytest.raises(ConfigError, match='must be one of MY-OIL, custom'):
        load_sim_config(oils_path=oils)


def test_a_config_file_with_no_section_for_the_solver_is_refused(tmp_path):
    """Empty, or written for another node: none of its values would apply, so say so."""
    empty = tmp_path / 'empty.yaml'
    empty.write_text('')
    other = tmp_path / 'other.yaml'
    other.write_text('skirt_node:\n  ros__parameters:\n    grid.n_axial: 12\n')
    with pytest.raises(ConfigError, match=r'empty.yaml: no .skirt_solver. or "/\*\*" '
                                          r'section \(it is empty\)'):
        load_sim_config(empty)
    with pytest.raises(ConfigError, match=r'other.yaml: no .skirt_solver. or "/\*\*" section '
                                          r'\(its sections: skirt_node\), so none'):
        load_sim_config(other)
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    grid.n_axial: 12\n')
    assert load_sim_config(shared).grid.n_axial == 12
    assert load_params(empty) == {}           # the node's own reading follows rcl: no error
