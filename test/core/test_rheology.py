"""Vogel viscosity, the datasheet fit and the Woschni liner temperature (MODEL 8)."""

import math

import numpy as np
import pytest

from skirt_ros.core.config import DEFAULTS
from skirt_ros.core.rheology import (
    fit_vogel_cst, liner_temperature_c, oil_temperature_c, PAPER_OILS, VogelOil,
    walther_viscosity_cst)


def test_sae30_at_100c_matches_the_papers_sanity_check():
    oil = VogelOil.from_table(PAPER_OILS['SAE-30'])
    assert oil.kinematic_viscosity_cst(100.0) == pytest.approx(12.2, abs=0.05)
    assert oil.viscosity_pa_s(100.0) == pytest.approx(10.2e-3, abs=0.05e-3)


def test_viscosity_is_density_times_kinematic_viscosity():
    oil = VogelOil.from_table(PAPER_OILS['SAE-50'])
    t = np.array([20.0, 80.0, 140.0])
    expected = 852.0 * 0.0223e-6 * np.exp(1518.0 / (122.6 + t))
    np.testing.assert_allclose(oil.viscosity_pa_s(t), expected, rtol=1e-14)


def test_vogel_fit_through_three_points_is_exact():
    points = ((30.0, 200.0), (90.0, 15.0), (160.0, 3.5))
    oil = VogelOil(850.0, *fit_vogel_cst(points))
    for t_c, nu in points:
        assert oil.kinematic_viscosity_cst(t_c) == pytest.approx(nu, rel=1e-12)


def test_walther_line_goes_through_its_two_points():
    points = ((40.0, 100.0), (100.0, 11.0))
    np.testing.assert_allclose(walther_viscosity_cst([40.0, 100.0], points), [100.0, 11.0],
                               rtol=1e-12)


@pytest.mark.parametrize('name', sorted(PAPER_OILS))
def test_datasheet_fit_round_trips_the_papers_oils(name):
    table = VogelOil.from_table(PAPER_OILS[name])
    nu40, nu100 = table.kinematic_viscosity_cst(40.0), table.kinematic_viscosity_cst(100.0)
    fitted = VogelOil.from_datasheet(table.density_kg_m3, nu40, nu100)
    assert fitted.kinematic_viscosity_cst(40.0) == pytest.approx(nu40, rel=1e-12)
    assert fitted.kinematic_viscosity_cst(100.0) == pytest.approx(nu100, rel=1e-12)
    # Outside 40-100 degC the D341 extrapolation and the paper's Vogel constants part:
    # measured 5 % (SAE-20) to 13 % (SAE-50) at 150 degC.
    assert abs(fitted.kinematic_viscosity_cst(150.0) /
               table.kinematic_viscosity_cst(150.0) - 1.0) < 0.15


def test_datasheet_fit_matches_astm_d341_at_the_third_point():
    fitted = VogelOil.from_datasheet(850.0, 100.0, 11.0)
    d341 = walther_viscosity_cst(150.0, ((40.0, 100.0), (100.0, 11.0)))
    assert fitted.kinematic_viscosity_cst(150.0) == pytest.approx(d341, rel=1e-12)


def test_default_thermal_settings_give_a_viscosity_ratio_of_about_two():
    """The paper's Fig. 4: viscosity varies about x2 between TDC and BDC, for every oil."""
    t_top, t_bottom = DEFAULTS['thermal.liner_temperature_tdc_c'], \
        DEFAULTS['thermal.liner_temperature_bdc_c']
    stroke_m = 2 * DEFAULTS['engine.crank_radius_m']
    t_tdc = oil_temperature_c(0.0, stroke_m, t_top, t_bottom)
    t_bdc = oil_temperature_c(stroke_m, stroke_m, t_top, t_bottom)
    assert (t_tdc, t_bdc) == (t_top, t_bottom)
    for name, entry in PAPER_OILS.items():
        oil = VogelOil.from_table(entry)
        ratio = oil.viscosity_pa_s(t_bdc) / oil.viscosity_pa_s(t_tdc)
        # Vogel: the density and a0 cancel in the ratio.
        theta1, theta2 = entry['vogel_theta1_c'], entry['vogel_theta2_c']
        assert ratio == pytest.approx(
            np.exp(theta1 / (theta2 + t_bdc) - theta1 / (theta2 + t_tdc)), rel=1e-12)
        assert 1.8 < ratio < 2.3, name  # SAE-20 1.88, SAE-30 2.07, SAE-50 2.26


def test_woschni_profile_is_a_square_root_of_the_stroke_fraction():
    x = np.array([0.0, 0.25, 1.0]) * 0.08
    np.testing.assert_allclose(liner_temperature_c(x, 0.08, 150.0, 110.0),
                               [150.0, 130.0, 110.0], rtol=1e-14)
    # round-off outside [0, S] is clipped, never NaN
    assert liner_temperature_c(-1e-12, 0.08, 150.0, 110.0) == 150.0
    assert liner_temperature_c(0.08 + 1e-12, 0.08, 150.0, 110.0) == 110.0


def test_bad_oils_are_refused():
    with pytest.raises(ValueError, match='nu40 > nu100'):
        VogelOil.from_datasheet(850.0, 10.0, 11.0)
    with pytest.raises(ValueError, match='density_kg_m3'):
        VogelOil(-1.0, 0.02, 1000.0, 100.0)
    with pytest.raises(ValueError, match='a0_cst'):
        VogelOil(850.0, math.nan, 1000.0, 100.0)
    with pytest.raises(ValueError, match='-theta2'):
        VogelOil(850.0, 0.02, 1000.0, 100.0).viscosity_pa_s(-150.0)
    with pytest.raises(ValueError, match='fall strictly'):
        fit_vogel_cst(((40.0, 10.0), (100.0, 20.0), (150.0, 5.0)))
