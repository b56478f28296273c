"""SimConfig: every key validated (type, finite, range, choices), defaults, round trip."""

import math

import pytest

from skirt_ros.core.config import (
    ConfigError, DEFAULTS, EngineConfig, PARAMETER_BY_KEY, PARAMETERS, SimConfig)
from skirt_ros.core.rheology import PAPER_OILS, VogelOil


def test_defaults_build_and_round_trip_through_to_flat():
    cfg = SimConfig.from_flat({})
    flat = cfg.to_flat()
    assert flat == {p.key: p.default for p in PARAMETERS}
    assert SimConfig.from_flat(flat) == cfg


def test_every_default_passes_its_own_range():
    for p in PARAMETERS:
        if p.choices:
            assert p.default in p.choices, p.key
        for value in (p.default if p.value_type is list else [p.default]):  # a list: each
            if p.low is not None:
                assert value > p.low or (p.low_inclusive and value == p.low), p.key
            if p.high is not None:
                assert value < p.high or (p.high_inclusive and value == p.high), p.key


def test_engine_derived_quantities():
    engine = SimConfig.from_flat({}).engine
    assert engine.stroke_m == pytest.approx(0.0836)
    assert engine.displacement_m3 == pytest.approx(math.pi * 0.0415 ** 2 * 0.0836, rel=1e-14)


@pytest.mark.parametrize('key, value, message', [
    ('piston.radial_clearance_m', -1e-05,
     'piston.radial_clearance_m = -1e-05: must be in (0, 0.001] m'),
    ('oil.name', 'SAE-99', "oil.name = 'SAE-99': must be one of SAE-20, SAE-30, SAE-50, custom"),
    ('engine.speed_rpm', 0.0, 'engine.speed_rpm = 0.0: must be in (0, 20000] rpm'),
    ('engine.speed_rpm', 25000.0, 'must be in (0, 20000] rpm'),
    ('engine.bore_m', math.nan, 'engine.bore_m = nan: must be a finite number in (0, 0.5] m'),
    ('engine.bore_m', math.inf, 'must be a finite number'),
    ('engine.bore_m', '0.08', "engine.bore_m = '0.08': must be a number"),
    ('engine.bore_m', True, 'must be a number'),
    ('solver.step_deg', 0.0, 'solver.step_deg = 0.0: must be in (0, 30] deg'),
    ('solver.step_deg', 7.0, 'must divide 720 into a whole number of steps'),
    ('solver.step_deg', 45.0, 'must be in (0, 30] deg'),
    ('grid.n_axial', 3, 'grid.n_axial = 3: must be an integer in [4, 400]'),
    ('grid.n_circumferential', 201, 'must be an integer in [4, 200]'),
    ('grid.n_circumferential', 10.5, 'must be an integer'),
    ('elastic.enabled', 'yes', 'must be true or false'),
    ('contact.model', 'hertz', 'must be one of zhu_cheng, general'),
    ('contact.boundary_friction_coefficient', 1.5, 'must be in [0, 1]'),
    ('piston.profile.table_profile_m', [0.0, math.nan], 'must be a list of finite numbers'),
])
def test_bad_values_are_refused_with_key_and_range(key, value, message):
    with pytest.raises(ConfigError) as err:
        SimConfig.from_flat({key: value})
    assert message in str(err.value)


def test_integral_floats_are_accepted_for_integers():
    assert SimConfig.from_flat({'grid.n_axial': 40.0}).grid.n_axial == 40


def test_unknown_key_is_refused_with_a_close_match():
    with pytest.raises(ConfigError, match="did you mean 'piston.radial_clearance_m'"):
        SimConfig.from_flat({'piston.radial_clearence_m': 2e-5})
    with pytest.raises(ConfigError, match="unknown configuration key 'zzz'"):
        SimConfig.from_flat({'zzz': 1})


def test_conrod_must_be_longer_than_crank_plus_offset():
    with pytest.raises(ConfigError, match='engine.conrod_length_m = 0.04: must be >'):
        SimConfig.from_flat({'engine.conrod_length_m': 0.04})


def test_profile_table_must_be_consistent():
    with pytest.raises(ConfigError, match='same length'):
        SimConfig.from_flat({'piston.profile.kind': 'table',
                             'piston.profile.table_axial_position_m': [0.0, 0.01],
                             'piston.profile.table_profile_m': [0.0]})
    with pytest.raises(ConfigError, match='strictly increasing'):
        SimConfig.from_flat({'piston.profile.kind': 'table',
                             'piston.profile.table_axial_position_m': [0.0, 0.0],
                             'piston.profile.table_profile_m': [0.0, 1e-6]})
    cfg = SimConfig.from_flat({'piston.profile.kind': 'table',
                               'piston.profile.table_axial_position_m': [0, 0.0338],
                               'piston.profile.table_profile_m': [1e-5, 0.0]})
    assert cfg.piston.profile.table_axial_position_m == (0.0, 0.0338)


def test_named_oil_resolves_to_its_vogel_constants():
    cfg = SimConfig.from_flat({'oil.name': 'SAE-50'})
    assert cfg.oil.vogel == VogelOil.from_table(PAPER_OILS['SAE-50'])


def test_custom_oil_is_fitted_to_its_datasheet():
    cfg = SimConfig.from_flat({'oil.name': 'custom', 'oil.kinematic_viscosity_40c_cst': 68.0,
                               'oil.kinematic_viscosity_100c_cst': 8.7})
    assert cfg.oil.vogel.kinematic_viscosity_cst(40.0) == pytest.approx(68.0, rel=1e-12)
    assert cfg.oil.vogel.kinematic_viscosity_cst(100.0) == pytest.approx(8.7, rel=1e-12)
    with pytest.raises(ConfigError, match='oil.kinematic_viscosity_40c_cst'):
        SimConfig.from_flat({'oil.name': 'custom', 'oil.kinematic_viscosity_40c_cst': 5.0})


def test_oil_choices_follow_the_given_oils_table():
    oils = {'MY-OIL': dict(PAPER_OILS['SAE-20'])}
    assert SimConfig.from_flat({'oil.name': 'MY-OIL'}, oils).oil.vogel.a0_cst == 0.0580
    with pytest.raises(ConfigError, match='must be one of MY-OIL, custom'):
        SimConfig.from_flat({'oil.name': 'SAE-30'}, oils)


def test_updated_changes_only_the_given_keys():
    cfg = SimConfig.from_flat({})
    new = cfg.updated({'contact.boundary_friction_coefficient': 0.1})
    assert new.contact.boundary_friction_coefficient == 0.1
    assert new.to_flat() == {**cfg.to_flat(), 'contact.boundary_friction_coefficient': 0.1}


def test_a_section_validates_alone_and_ignores_other_prefixes():
    engine = EngineConfig.from_flat({'engine.speed_rpm': 3000.0, 'virtual_engine.x': 1})
    assert engine.speed_rpm == 3000.0
    assert engine.bore_m == DEFAULTS['engine.bore_m']


def test_only_oil_and_boundary_friction_are_runtime_changeable():
    changeable = {p.key for p in PARAMETERS if p.runtime_changeable}
    assert changeable == {k for k in PARAMETER_BY_KEY if k.startswith('oil.')} | {
        'contact.boundary_friction_coefficient'}
