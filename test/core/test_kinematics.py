"""Slider-crank: derivatives against finite differences, closed form without pin offset."""

import math

import numpy as np
import pytest

from skirt_ros.core.kinematics import omega_rad_s, SliderCrank

R_M, L_M, CP_M = 0.0418, 0.133, 0.001
OMEGA = omega_rad_s(1000.0)
PHI = np.radians(np.arange(0.5, 720.0, 7.3))


def central_difference(f, phi, step=1e-4):
    return (f(phi + step) - f(phi - step)) / (2.0 * step)


@pytest.mark.parametrize('offset_m', [0.0, CP_M, -CP_M])
def test_speed_and_acceleration_match_finite_differences(offset_m):
    crank = SliderCrank(R_M, L_M, offset_m)
    state = crank.state(PHI, OMEGA)
    speed_fd = OMEGA * central_difference(crank.x_m, PHI)
    accel_fd = OMEGA * central_difference(lambda p: crank.state(p, OMEGA).piston_speed_m_s, PHI)
    scale_u = np.max(np.abs(state.piston_speed_m_s))
    scale_a = np.max(np.abs(state.piston_acceleration_m_s2))
    assert np.max(np.abs(state.piston_speed_m_s - speed_fd)) < 1e-6 * scale_u
    assert np.max(np.abs(state.piston_acceleration_m_s2 - accel_fd)) < 1e-6 * scale_a


def test_conrod_rates_match_finite_differences():
    crank = SliderCrank(R_M, L_M, CP_M)
    state = crank.state(PHI, OMEGA)
    rate_fd = OMEGA * central_difference(crank.conrod_angle_rad, PHI)
    accel_fd = OMEGA * central_difference(
        lambda p: crank.state(p, OMEGA).conrod_angular_velocity_rad_s, PHI)
    assert np.max(np.abs(state.conrod_angular_velocity_rad_s - rate_fd)) < 1e-6 * OMEGA
    assert np.max(np.abs(state.conrod_angular_acceleration_rad_s2 - accel_fd)) < \
        1e-6 * OMEGA ** 2


def test_without_offset_x_is_the_textbook_closed_form():
    lam = R_M / L_M
    closed = R_M * (1 - np.cos(PHI)) + L_M * (1 - np.sqrt(1 - lam ** 2 * np.sin(PHI) ** 2))
    np.testing.assert_allclose(SliderCrank(R_M, L_M).x_m(PHI), closed, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.sin(SliderCrank(R_M, L_M).conrod_angle_rad(PHI)),
                               lam * np.sin(PHI), atol=1e-15)


def test_offset_crank_spans_from_zero_to_its_exact_stroke():
    crank = SliderCrank(R_M, L_M, CP_M)
    x = crank.x_m(np.radians(np.linspace(0.0, 360.0, 360001)))
    stroke = math.sqrt((L_M + R_M) ** 2 - CP_M ** 2) - math.sqrt((L_M - R_M) ** 2 - CP_M ** 2)
    assert x.min() == pytest.approx(0.0, abs=1e-12)
    assert x.max() == pytest.approx(stroke, rel=1e-9)


def test_pin_offset_towards_thrust_turns_the_side_force_before_firing_tdc():
    crank = SliderCrank(R_M, L_M, CP_M)
    # sin(Phi) = 0 where r sin(phi) = -C_p: just before 360 deg
    zero_deg = 360.0 - math.degrees(math.asin(CP_M / R_M))
    assert crank.conrod_angle_rad(math.radians(zero_deg)) == pytest.approx(0.0, abs=1e-15)
    assert crank.conrod_angle_rad(math.radians(360.0)) > 0.0


def test_kinematics_are_720_periodic_and_speed_is_omega_times_stroke_scale():
    crank = SliderCrank(R_M, L_M, CP_M)
    a, b = crank.state(PHI, OMEGA), crank.state(PHI + 4 * math.pi, OMEGA)
    np.testing.assert_allclose(a.piston_speed_m_s, b.piston_speed_m_s, atol=1e-12)
    # mean |U| over a revolution is (path 2 S) / (time 60 / rpm), S the exact offset stroke
    phi = np.radians(np.arange(0.0, 360.0, 0.01))
    mean_speed = np.mean(np.abs(crank.state(phi, OMEGA).piston_speed_m_s))
    stroke = math.sqrt((L_M + R_M) ** 2 - CP_M ** 2) - math.sqrt((L_M - R_M) ** 2 - CP_M ** 2)
    assert mean_speed == pytest.approx(2 * stroke * 1000.0 / 60.0, rel=1e-6)


def test_locked_crank_is_refused():
    with pytest.raises(ValueError, match='l > r'):
        SliderCrank(0.05, 0.05)
