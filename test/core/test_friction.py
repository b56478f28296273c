"""Friction: Couette and Poiseuille films, momentum balance, power, FMEP, Stribeck."""

import math

import numpy as np
import pytest

from skirt_ros.core.friction import (
    contact_friction_n, fmep_pa, friction_coefficient, friction_work_j,
    hydrodynamic_friction_n, hydrodynamic_shear_pa, power_loss_w, stribeck_number)
from skirt_ros.core.geometry import SkirtGrid
from skirt_ros.core.kinematics import omega_rad_s, SliderCrank

GRID = SkirtGrid(21, 11, 0.0338, 37.5, 0.0415)
MU, H = 0.01, 10e-6


def test_pure_couette_film_gives_mu_u_a_over_h_against_the_motion():
    h = np.full(GRID.shape, H)
    for speed in (7.5, -3.0):
        force = hydrodynamic_friction_n(np.zeros(GRID.shape), h, MU, speed, GRID)
        assert force == pytest.approx(-MU * speed * GRID.land_area_m2 / H, rel=1e-13)
        assert power_loss_w(force, speed) > 0.0


def test_cavitated_couette_is_scaled_by_the_fill_fraction():
    h = np.full(GRID.shape, H)
    full = hydrodynamic_friction_n(np.zeros(GRID.shape), h, MU, 5.0, GRID)
    half = hydrodynamic_friction_n(np.zeros(GRID.shape), h, MU, 5.0, GRID,
                                   fill_fraction=np.full(GRID.shape, 0.5))
    assert half == pytest.approx(0.5 * full, rel=1e-14)


def test_pure_poiseuille_film_balances_the_momentum_of_the_oil():
    # p falls linearly down the skirt, no sliding: the oil is pushed in +y and, by the
    # momentum balance of the film, each wall carries half of (p(0) - p(L)) h per width.
    p0, length = 2e6, GRID.skirt_length_m
    p = p0 * (1.0 - GRID.axial_position_m / length)[:, None] * np.ones(GRID.shape)
    h = np.full(GRID.shape, H)
    tau = hydrodynamic_shear_pa(p, h, MU, 0.0, GRID.axial_position_m)
    np.testing.assert_allclose(tau, H * p0 / (2 * length), rtol=1e-12)
    width_m = GRID.land_area_m2 / length
    force = hydrodynamic_friction_n(p, h, MU, 0.0, GRID)
    assert force == pytest.approx(0.5 * p0 * H * width_m, rel=1e-12)


def test_poiseuille_term_uses_an_exact_gradient_for_a_parabolic_pressure():
    y = GRID.axial_position_m
    p = (1e6 * (y / GRID.skirt_length_m) * (1 - y / GRID.skirt_length_m))[:, None] * \
        np.ones(GRID.shape)
    tau = hydrodynamic_shear_pa(p, np.full(GRID.shape, H), MU, 0.0, y)
    dp_dy = 1e6 * (1 - 2 * y / GRID.skirt_length_m) / GRID.skirt_length_m
    np.testing.assert_allclose(tau[:, 0], -0.5 * H * dp_dy, rtol=1e-9, atol=1e-9)


def test_contact_friction_opposes_the_motion_with_cf_times_load():
    p_c = np.zeros(GRID.shape)
    p_c[5:8, 2:4] = 3e6
    load = GRID.integrate(p_c)
    assert contact_friction_n(p_c, 0.15, 4.0, GRID) == pytest.approx(-0.15 * load)
    assert contact_friction_n(p_c, 0.15, -4.0, GRID) == pytest.approx(0.15 * load)
    assert contact_friction_n(p_c, 0.15, 0.0, GRID) == 0.0


def test_fmep_of_a_constant_friction_opposing_motion_is_four_strokes_of_work():
    crank = SliderCrank(0.0418, 0.133, 0.0)
    phi = np.radians(np.arange(0.0, 720.0, 0.1) + 0.05)   # no sample on a dead centre
    state = crank.state(phi, omega_rad_s(1000.0))
    magnitude = 25.0
    force = -magnitude * np.sign(state.piston_speed_m_s)
    bore, stroke = 0.083, 0.0836
    expected = magnitude * 4 * stroke / (math.pi * (bore / 2) ** 2 * stroke)
    # the trapezoid misses only the 4 segments straddling a dead centre: ~ 2 x(0.05 deg) / S
    assert fmep_pa(force, state.x_m, bore, stroke) == pytest.approx(expected, rel=1e-6)


def test_friction_work_is_the_time_integral_of_the_power_loss():
    crank = SliderCrank(0.0418, 0.133, 0.001)
    omega = omega_rad_s(2000.0)
    phi = np.radians(np.arange(0.0, 720.0, 0.05))
    state = crank.state(phi, omega)
    force = -30.0 * state.piston_speed_m_s + 4e4 * state.x_m ** 2   # viscous + conservative
    work = friction_work_j(force, state.x_m)
    power = power_loss_w(force, state.piston_speed_m_s)
    dt = np.radians(0.05) / omega
    assert work == pytest.approx(np.sum(power) * dt, rel=1e-5)
    # a force that depends on x alone does no net work round the closed cycle
    assert work == pytest.approx(friction_work_j(-30.0 * state.piston_speed_m_s, state.x_m),
                                 rel=1e-4)


def test_stribeck_number_and_friction_coefficient():
    assert stribeck_number(0.01, -5.0, 200.0, 2e-3, 0.03) == pytest.approx(
        0.01 * 5.0 / ((200.0 / 2e-3) * 0.03))
    assert stribeck_number(0.01, 0.0, 0.0, 2e-3, 0.03) == 0.0
    assert stribeck_number(0.01, 1.0, 0.0, 2e-3, 0.03) == math.inf
    assert friction_coefficient(-12.0, 400.0) == pytest.approx(0.03)
    assert friction_coefficient(0.0, 0.0) == 0.0


def test_friction_work_refuses_mismatched_arrays():
    with pytest.raises(ValueError, match='same length'):
        friction_work_j(np.zeros(3), np.zeros(4))
