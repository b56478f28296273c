"""The oil over the film (issue 19 items 2, 3): Cross fitted to a datasheet, Roelands."""

import math

import numpy as np
import pytest

from skirt_ros.core.config import ConfigError, SimConfig
from skirt_ros.core.rheology import critical_shear_rate_1_s, cross_viscosity_pa_s
from skirt_ros.core.rheology import film_viscosity, HTHS_SHEAR_RATE_1_S, roelands_factor

# A 5W-30 datasheet (the values of a typical SAE J300 5W-30): density, KV40, KV100, HTHS150.
MULTIGRADE = {'oil.name': 'custom', 'oil.density_kg_m3': 850.0,
              'oil.kinematic_viscosity_40c_cst': 62.0, 'oil.kinematic_viscosity_100c_cst': 10.5,
              'oil.hths_viscosity_150c_mpa_s': 3.1}


def _film(flat):
    return SimConfig.from_flat(flat).oil.film


def _node_viscosity_pa_s(film, t_c, shear_rate_1_s, p_pa=0.0):
    """film_viscosity at one node of film |u| / h = shear_rate_1_s, pressure p_pa."""
    out = np.empty((1, 1))
    h = np.array([[5e-6]])
    film_viscosity(float(film.vogel.viscosity_pa_s(t_c)), shear_rate_1_s * 5e-6, h,
                   np.array([[p_pa]]), film.rheology, out)
    return out[0, 0]


def test_the_fit_goes_through_every_datasheet_point():
    """KV40 and KV100 at low shear (the Vogel fit), HTHS at 150 degC and 10^6 1/s (Cross)."""
    film = _film(MULTIGRADE)
    assert film.shear_thinning
    assert film.vogel.kinematic_viscosity_cst(40.0) == pytest.approx(62.0, rel=1e-12)
    assert film.vogel.kinematic_viscosity_cst(100.0) == pytest.approx(10.5, rel=1e-12)
    for t_c, nu_cst in ((40.0, 62.0), (100.0, 10.5)):   # the kernel at a vanishing shear rate
        mu = _node_viscosity_pa_s(film, t_c, 1e-12)     # thinned by (1e-12 / gamma_c)^m
        assert mu == pytest.approx(850.0 * nu_cst * 1e-6, rel=1e-9)
    assert _node_viscosity_pa_s(film, 150.0, HTHS_SHEAR_RATE_1_S) == pytest.approx(3.1e-3,
                                                                                   rel=1e-12)


def test_cross_has_both_newtonian_limits_and_shifts_with_temperature():
    """mu_0 at low shear, r mu_0 at high shear; gamma_c mu_0 is constant for shift s = 1."""
    film = _film(MULTIGRADE)
    r = film.rheology
    for t_c in (60.0, 150.0):
        mu_0 = float(film.vogel.viscosity_pa_s(t_c))
        rate_c = critical_shear_rate_1_s(mu_0, r)
        assert cross_viscosity_pa_s(mu_0, 0.0, rate_c, r.cross_viscosity_ratio,
                                    r.cross_exponent) == mu_0
        assert cross_viscosity_pa_s(mu_0, 1e6 * rate_c, rate_c, r.cross_viscosity_ratio,
                                    r.cross_exponent) == pytest.approx(
            r.cross_viscosity_ratio * mu_0, rel=1e-3)
        # half way between the limits at the critical shear rate
        assert cross_viscosity_pa_s(mu_0, rate_c, rate_c, r.cross_viscosity_ratio,
                                    r.cross_exponent) == pytest.approx(
            0.5 * (1.0 + r.cross_viscosity_ratio) * mu_0, rel=1e-12)
        assert rate_c * mu_0 == pytest.approx(r.critical_shear_rate_150c_1_s
                                              * r.viscosity_150c_pa_s, rel=1e-12)


def test_roelands_starts_at_slope_alpha_and_stays_below_barus():
    """The slope d ln mu / dp is alpha at p = 0; Z < 1 bends it below Barus' exp(alpha p)."""
    alpha, mu_0 = 1.5e-8, 0.01
    dp = 1e3
    slope = math.log(roelands_factor(mu_0, dp, alpha)) / dp
    assert slope == pytest.approx(alpha, rel=1e-5)
    assert roelands_factor(mu_0, 0.0, alpha) == 1.0
    assert roelands_factor(mu_0, 5e7, 0.0) == 1.0
    for p in (1e7, 5e7, 1e8):
        factor = roelands_factor(mu_0, p, alpha)
        assert 1.0 < factor < math.exp(alpha * p)


def test_film_viscosity_per_node_combines_pressure_and_shear():
    """Each node: Cross at |u| / h of the Roelands viscosity, gamma_c shifted with it."""
    film = _film({**MULTIGRADE, 'oil.pressure_viscosity_coefficient_1_pa': 2e-8})
    r = film.rheology
    mu_0 = float(film.vogel.viscosity_pa_s(120.0))
    h = np.array([[2e-6, 5e-6, 20e-6], [1e-12, 3e-6, 8e-6]])
    p = np.array([[0.0, 2e7, 4e7], [1e6, 0.0, 3e7]])
    u = -9.0
    out = np.empty(h.shape)
    film_viscosity(mu_0, u, h, p, r, out)
    for (i, j), h_ij in np.ndenumerate(h):
        mu_p = mu_0 * roelands_factor(mu_0, p[i, j], 2e-8)
        rate = 9.0 / max(h_ij, 1e-9)
        expected = cross_viscosity_pa_s(mu_p, rate, critical_shear_rate_1_s(mu_p, r),
                                        r.cross_viscosity_ratio, r.cross_exponent)
        assert out[i, j] == pytest.approx(expected, rel=1e-14)
    assert out[0, 2] > out[0, 0]    # thicker film and higher pressure: more viscous


def test_a_newtonian_oil_is_its_vogel_viscosity_at_every_node():
    """Single grade (no HTHS), or shear thinning off, and alpha = 0: mu(T) exactly."""
    for flat in ({}, {**MULTIGRADE, 'oil.shear_thinning': False}):
        film = _film(flat)
        assert not film.shear_thinning
        mu_0 = float(film.vogel.viscosity_pa_s(100.0))
        out = np.empty((3, 4))
        film_viscosity(mu_0, 12.0, np.full((3, 4), 1e-6), np.full((3, 4), 5e7), film.rheology,
                       out)
        assert np.all(out == mu_0)


@pytest.mark.parametrize('flat, key', [
    ({**MULTIGRADE, 'oil.hths_viscosity_150c_mpa_s': 6.0}, 'oil.hths_viscosity_150c_mpa_s'),
    ({**MULTIGRADE, 'oil.hths_viscosity_150c_mpa_s': 1.0}, 'oil.hths_viscosity_150c_mpa_s'),
    ({**MULTIGRADE, 'oil.cross_exponent': 0.0}, 'oil.cross_exponent'),
    ({**MULTIGRADE, 'oil.cross_viscosity_ratio': 1.0}, 'oil.cross_viscosity_ratio'),
    ({'oil.pressure_viscosity_coefficient_1_pa': -1e-8}, 'oil.pressure_viscosity_coefficient'),
])
def test_bad_rheology_values_name_the_key(flat, key):
    """HTHS outside (r mu_0(150), mu_0(150)) or parameters out of range: one clear line."""
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')) as err:
        SimConfig.from_flat(flat)
    assert '\n' not in str(err.value)


def test_the_viscositys_slope_with_the_film_is_its_central_difference():
    """film_viscosity_slope's d mu / d h equals central differences of film_viscosity."""
    from skirt_ros.core.rheology import film_viscosity_slope
    film = _film({**MULTIGRADE, 'oil.pressure_viscosity_coefficient_1_pa': 2e-8})
    mu_0 = float(film.vogel.viscosity_pa_s(120.0))
    h = np.array([[0.5e-6, 2e-6, 5e-6], [20e-6, 3e-6, 8e-6]])
    p = np.array([[0.0, 2e7, 4e7], [1e6, 0.0, 3e7]])
    mu, slope = np.empty(h.shape), np.empty(h.shape)
    film_viscosity_slope(mu_0, -9.0, h, p, film.rheology, mu, slope)
    plain = np.empty(h.shape)
    film_viscosity(mu_0, -9.0, h, p, film.rheology, plain)
    np.testing.assert_array_equal(mu, plain)
    ends = []
    for sign in (1.0, -1.0):
        out = np.empty(h.shape)
        film_viscosity(mu_0, -9.0, h * (1.0 + sign * 1e-6), p, film.rheology, out)
        ends.append(out)
    central = (ends[0] - ends[1]) / (2e-6 * h)
    assert np.all(slope > 0.0)      # a thinner film shears faster: thinner oil
    np.testing.assert_allclose(slope, central, rtol=1e-6)
    # A Newtonian oil's viscosity does not follow the film.
    newtonian = _film({})
    film_viscosity_slope(mu_0, -9.0, h, p, newtonian.rheology, mu, slope)
    assert np.all(slope == 0.0) and np.all(mu == mu_0)
