"""Waviness contact: Zhu-Cheng values, the general correlation's inverse and derivatives."""

import numpy as np
import pytest

from skirt_ros.core.config import SimConfig
from skirt_ros.core.contact import (
    correlation_delta_m, GeneralWavinessContact, make_contact_model, ZhuChengContact)

OMEGA_M = 3.5e-6


def general():
    return GeneralWavinessContact(OMEGA_M, 1.0e-3, 1.0e11)


def test_zhu_cheng_values():
    contact = ZhuChengContact(OMEGA_M)
    h = np.array([OMEGA_M - 1e-6, 0.0])
    expected = 5.464e13 * np.array([1e-6, OMEGA_M]) ** 1.0552
    np.testing.assert_allclose(contact.pressure_pa(h), expected, rtol=1e-14)
    # 1 um of interference carries about 26 MPa
    assert contact.pressure_pa(OMEGA_M - 1e-6) == pytest.approx(2.6e7, rel=0.02)


@pytest.mark.parametrize('model', [ZhuChengContact(OMEGA_M), general()])
def test_no_contact_and_zero_derivative_above_the_wave_height(model):
    h = np.array([OMEGA_M, OMEGA_M * 1.5, 1e-3])
    p, dp = model.pressure_and_derivative(h)
    assert np.all(p == 0.0) and np.all(dp == 0.0)


@pytest.mark.parametrize('model', [ZhuChengContact(OMEGA_M), general()])
def test_derivative_matches_central_differences(model):
    # includes h < 0 (solver iterates) and, for the general model, past the linear cap
    h = np.linspace(-12e-6, 0.98 * OMEGA_M, 57)
    step = 1e-12
    _, dp = model.pressure_and_derivative(h)
    fd = (model.pressure_pa(h + step) - model.pressure_pa(h - step)) / (2 * step)
    np.testing.assert_allclose(dp, fd, rtol=2e-5)
    assert np.all(dp < 0.0)


def test_general_inverse_round_trips_to_round_off():
    model = general()
    delta = np.concatenate([np.geomspace(1e-12, 4.0, 300) * OMEGA_M, [0.0]])
    x = model.solve_x_m(delta)
    np.testing.assert_allclose(correlation_delta_m(x, OMEGA_M), delta, rtol=1e-13, atol=0)
    assert x[-1] == 0.0


def test_general_pressure_is_x_times_modulus_over_wave_length():
    model = general()
    h = np.array([2.0e-6, 0.5e-6])
    x = model.solve_x_m(OMEGA_M - h)
    np.testing.assert_allclose(model.pressure_pa(h), x * 1.0e11 / 1.0e-3, rtol=1e-15)


def test_default_general_correlation_stays_close_to_zhu_cheng():
    cfg = SimConfig.from_flat({'contact.model': 'general'}).contact
    model, reference = make_contact_model(cfg), ZhuChengContact(cfg.wave_height_m)
    h = cfg.wave_height_m * (1.0 - np.geomspace(0.01, 0.5, 50))
    ratio = model.pressure_pa(h) / reference.pressure_pa(h)
    # measured -21 % / +23 % over delta in [0.01, 0.5] Omega (docs/MODEL_CHOICES.md)
    assert ratio.min() > 0.75 and ratio.max() < 1.25


def test_contact_model_is_chosen_by_config_and_bad_values_refused():
    assert isinstance(make_contact_model(SimConfig.from_flat({}).contact), ZhuChengContact)
    with pytest.raises(ValueError, match='contact.wave_height_m'):
        ZhuChengContact(0.0)
    with pytest.raises(ValueError, match='contact.wave_length_m'):
        GeneralWavinessContact(OMEGA_M, -1.0, 1e11)
