"""
Oil viscosity (Vogel), datasheet fit (ASTM D341 + Vogel) and liner temperature (MODEL 8).

Vogel: nu(T) = a0 * exp(theta1 / (theta2 + T)) [cSt, T in degC], mu = rho * nu * 1e-6 [Pa s].
Over the film (docs/RHEOLOGY.md): Roelands pressure-viscosity and Cross shear thinning at
the Couette shear rate |u| / h, one compiled function (film_viscosity) for the stepper.
"""

from collections import namedtuple
from dataclasses import dataclass
import math

from numba import njit
import numpy as np

from skirt_ros.core.reynolds import H_FLOOR_M

CST_TO_M2_S = 1e-6

# The paper's Table 1 (Kellaci et al. 2010); config/oils.yaml holds the same values
# (a test keeps them equal): density_kg_m3, vogel_a0_cst, vogel_theta1_c, vogel_theta2_c.
PAPER_OILS = {
    'SAE-20': {'density_kg_m3': 832.0, 'vogel_a0_cst': 0.0580,
               'vogel_theta1_c': 1028.0, 'vogel_theta2_c': 108.0},
    'SAE-30': {'density_kg_m3': 839.0, 'vogel_a0_cst': 0.0274,
               'vogel_theta1_c': 1361.0, 'vogel_theta2_c': 123.3},
    'SAE-50': {'density_kg_m3': 852.0, 'vogel_a0_cst': 0.0223,
               'vogel_theta1_c': 1518.0, 'vogel_theta2_c': 122.6},
}

# Third point of the datasheet fit: ASTM D341 (Walther) extrapolated to this temperature.
DATASHEET_THIRD_POINT_C = 150.0


def _walther_z(nu_cst):
    """Return log10(log10(nu + 0.7)), the ASTM D341 ordinate (valid for nu >= 2 cSt)."""
    return np.log10(np.log10(np.asarray(nu_cst, dtype=float) + 0.7))


def walther_viscosity_cst(t_c, points):
    """Kinematic viscosity [cSt] at t_c from the ASTM D341 line through two (T degC, nu cSt)."""
    (t1, nu1), (t2, nu2) = points
    x1, x2 = math.log10(t1 + 273.15), math.log10(t2 + 273.15)
    z1, z2 = _walther_z(nu1), _walther_z(nu2)
    slope = (z2 - z1) / (x2 - x1)
    z = z1 + slope * (np.log10(np.asarray(t_c, dtype=float) + 273.15) - x1)
    return 10.0 ** (10.0 ** z) - 0.7


def fit_vogel_cst(points):
    """
    Return (a0_cst, theta1_c, theta2_c) of the Vogel curve through three (T degC, nu cSt).

    ln nu = ln a0 + theta1 / (theta2 + T) has a closed-form solution: the ratio of the
    log differences fixes theta2, then theta1 and a0 follow.
    """
    (t1, n1), (t2, n2), (t3, n3) = sorted(points)
    y1, y2, y3 = math.log(n1), math.log(n2), math.log(n3)
    if not (y1 > y2 > y3):
        raise ValueError('Vogel fit: viscosity must fall strictly with temperature, got '
                         f'{n1:g}, {n2:g}, {n3:g} cSt at {t1:g}, {t2:g}, {t3:g} degC')
    ratio = (y1 - y2) / (y2 - y3)
    denominator = ratio * (t3 - t2) - (t2 - t1)
    if denominator == 0.0:
        raise ValueError('Vogel fit: the three points lie on an Arrhenius-like line '
                         '(theta2 is infinite)')
    theta2 = ((t2 - t1) * t3 - ratio * (t3 - t2) * t1) / denominator
    if theta2 + t1 <= 0.0:
        raise ValueError(f'Vogel fit: theta2 = {theta2:g} degC puts the pole above '
                         f'{t1:g} degC; the points are not Vogel-like')
    theta1 = (y1 - y2) * (theta2 + t1) * (theta2 + t2) / (t2 - t1)
    a0 = math.exp(y1 - theta1 / (theta2 + t1))
    return a0, theta1, theta2


@njit(cache=True, nogil=True)
def vogel_cst(t_c, a0_cst, theta1_c, theta2_c):
    """Vogel's nu = a0 exp(theta1 / (theta2 + T)) [cSt]; T [degC], a float or an array."""
    return a0_cst * np.exp(theta1_c / (theta2_c + t_c))


@dataclass(frozen=True)
class VogelOil:
    """A Vogel oil: density and the constants a0 [cSt], theta1 [degC], theta2 [degC]."""

    density_kg_m3: float
    a0_cst: float
    theta1_c: float
    theta2_c: float

    def __post_init__(self):
        """Refuse constants that make the viscosity meaningless."""
        for name in ('density_kg_m3', 'a0_cst', 'theta1_c'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'VogelOil.{name} = {value!r}: must be finite and > 0')
        if not math.isfinite(self.theta2_c):
            raise ValueError(f'VogelOil.theta2_c = {self.theta2_c!r}: must be finite')

    def kinematic_viscosity_cst(self, t_c):
        """Kinematic viscosity [cSt] at temperature t_c [degC] (scalar or array)."""
        scalar = isinstance(t_c, float)     # the stepper's case
        t = t_c if scalar else np.asarray(t_c, dtype=float)
        if (t + self.theta2_c <= 0.0) if scalar else np.any(t + self.theta2_c <= 0.0):
            raise ValueError(f'oil temperature {t_c!r} degC: must be > -theta2 = '
                             f'{-self.theta2_c:g} degC for the Vogel equation')
        if scalar or t.ndim == 0:
            return vogel_cst(float(t), self.a0_cst, self.theta1_c, self.theta2_c)
        return vogel_cst(t, self.a0_cst, self.theta1_c, self.theta2_c)

    def viscosity_pa_s(self, t_c):
        """Dynamic viscosity [Pa s] at temperature t_c [degC] (scalar or array)."""
        return self.density_kg_m3 * CST_TO_M2_S * self.kinematic_viscosity_cst(t_c)

    def kernel_args(self):
        """(density, a0, theta1, theta2), as the compiled stepper takes the oil."""
        return self.density_kg_m3, self.a0_cst, self.theta1_c, self.theta2_c

    @classmethod
    def from_table(cls, entry):
        """Build from an oils.yaml / PAPER_OILS entry (density_kg_m3, vogel_*)."""
        return cls(float(entry['density_kg_m3']), float(entry['vogel_a0_cst']),
                   float(entry['vogel_theta1_c']), float(entry['vogel_theta2_c']))

    @classmethod
    def from_datasheet(cls, density_kg_m3, nu40_cst, nu100_cst,
                       third_point_c=DATASHEET_THIRD_POINT_C):
        """
        Fit Vogel to a datasheet: nu at 40 and 100 degC, plus a D341 point at third_point_c.

        Two points do not fix three constants; ASTM D341 (Walther), the standard way to
        extrapolate oil viscosity, supplies the third and Vogel goes through all three.
        """
        if not (nu40_cst > nu100_cst > 0.0):
            raise ValueError(f'datasheet viscosities 40 degC = {nu40_cst!r} cSt, 100 degC = '
                             f'{nu100_cst!r} cSt: need nu40 > nu100 > 0')
        datasheet = ((40.0, nu40_cst), (100.0, nu100_cst))
        nu3 = float(walther_viscosity_cst(third_point_c, datasheet))
        a0, theta1, theta2 = fit_vogel_cst(datasheet + ((third_point_c, nu3),))
        return cls(float(density_kg_m3), a0, theta1, theta2)


def liner_temperature_c(x_m, stroke_m, t_tdc_c, t_bdc_c):
    """
    Woschni liner temperature T(x) = T_TDC - (T_TDC - T_BDC) sqrt(x / S).

    x is measured down the liner from the TDC position of the point considered; it is
    clipped to [0, S] so round-off at the dead centres cannot make the root imaginary.
    """
    if isinstance(x_m, float):     # the stepper's case: compiled, for its kernel too
        return liner_temperature_at_c(x_m, stroke_m, t_tdc_c, t_bdc_c)
    ratio = np.clip(np.asarray(x_m, dtype=float) / stroke_m, 0.0, 1.0)
    return t_tdc_c - (t_tdc_c - t_bdc_c) * np.sqrt(ratio)


@njit(cache=True, nogil=True)
def liner_temperature_at_c(x_m, stroke_m, t_tdc_c, t_bdc_c):
    """liner_temperature_c at one position x_m (a float), compiled."""
    ratio = min(max(x_m / stroke_m, 0.0), 1.0)
    return t_tdc_c - (t_tdc_c - t_bdc_c) * math.sqrt(ratio)


def oil_temperature_c(piston_displacement_m, stroke_m, t_tdc_c, t_bdc_c):
    """
    Film temperature of one step: the liner temperature beside the middle of the skirt.

    A point of the skirt is x(phi) below its own TDC position, where x is the piston
    displacement, so the liner beside the skirt middle is at T(x(phi)) (MODEL 8).
    """
    return liner_temperature_c(piston_displacement_m, stroke_m, t_tdc_c, t_bdc_c)


# HTHS viscosity: measured at 150 degC and 10^6 1/s (ASTM D4683, D5481; SAE J300).
HTHS_TEMPERATURE_C = 150.0
HTHS_SHEAR_RATE_1_S = 1e6

# Roelands (1966): reference pressure [Pa] and ln of the viscosity [Pa s] it tends to.
ROELANDS_P0_PA = 1.96e8
ROELANDS_LN_MU_INF = math.log(6.31e-5)

# The oil over the film as the compiled stepper takes it (Rheology.kernel_args):
# shear_thinning: Cross on; cross_*: its viscosity ratio mu_inf / mu_0 and exponent;
# critical_shear_rate_150c_1_s, viscosity_150c_pa_s: the fitted critical shear rate and
# the low-shear viscosity at 150 degC; cross_temperature_shift: s in
# gamma_c(T) = gamma_c(150) (mu_0(150) / mu_0(T))^s; pressure_viscosity_coefficient_1_pa:
# Roelands' alpha (0: off).
FilmRheology = namedtuple('FilmRheology', [
    'shear_thinning', 'cross_viscosity_ratio', 'cross_exponent',
    'critical_shear_rate_150c_1_s', 'viscosity_150c_pa_s', 'cross_temperature_shift',
    'pressure_viscosity_coefficient_1_pa'])


@njit(cache=True, nogil=True)
def roelands_factor(mu_pa_s, p_pa, alpha_1_pa):
    """
    Roelands' mu(p) / mu(0) at gauge pressure p_pa for an oil of viscosity mu_pa_s at p = 0.

    The pressure-viscosity index Z = alpha p0 / (ln mu + 9.67) gives the initial slope
    d ln mu / dp = alpha; below p = 0 (never a solved field) and for alpha = 0: 1.
    """
    ln_ratio = math.log(mu_pa_s) - ROELANDS_LN_MU_INF
    if alpha_1_pa == 0.0 or p_pa <= 0.0 or ln_ratio <= 0.0:
        return 1.0
    z = alpha_1_pa * ROELANDS_P0_PA / ln_ratio
    return math.exp(ln_ratio * ((1.0 + p_pa / ROELANDS_P0_PA) ** z - 1.0))


@njit(cache=True, nogil=True)
def cross_viscosity_pa_s(mu_0_pa_s, shear_rate_1_s, critical_shear_rate_1_s, ratio, exponent):
    """Cross: mu_0 (r + (1 - r) / (1 + (gamma / gamma_c)^m)), r = mu_inf / mu_0 [Pa s]."""
    x = (shear_rate_1_s / critical_shear_rate_1_s) ** exponent
    return mu_0_pa_s * (ratio + (1.0 - ratio) / (1.0 + x))


@njit(cache=True, nogil=True)
def critical_shear_rate_1_s(mu_0_pa_s, rheology):
    """Cross's critical shear rate at low-shear viscosity mu_0 (time-temperature shift)."""
    shift = (rheology.viscosity_150c_pa_s / mu_0_pa_s) ** rheology.cross_temperature_shift
    return rheology.critical_shear_rate_150c_1_s * shift


@njit(cache=True, nogil=True)
def film_viscosity(mu_pa_s, u_m_s, h_m, p_pa, rheology, mu_out_pa_s):
    """
    Viscosity per node [Pa s] into mu_out_pa_s: the oil's mu_pa_s at the film temperature.

    Raised by Roelands at the node's pressure p_pa, then thinned by Cross at the
    Couette shear rate |u_m_s| / h_m (h floored as the Reynolds conductances are).
    Both off: mu_pa_s everywhere (the Newtonian oil; no arithmetic per node).
    """
    _film_viscosity(mu_pa_s, u_m_s, h_m, p_pa, rheology, mu_out_pa_s, mu_out_pa_s, False)


@njit(cache=True, nogil=True)
def film_viscosity_slope(mu_pa_s, u_m_s, h_m, p_pa, rheology, mu_out_pa_s, slope_out_pa_s_m):
    """
    film_viscosity, and its change with the film d mu / d h [Pa s / m] into slope_out_pa_s_m.

    Cross's thinning is the only dependence on h (the pressure is the lagged one): the
    land solves' tangent needs it, because the conductances are h^3 / (12 mu).
    """
    _film_viscosity(mu_pa_s, u_m_s, h_m, p_pa, rheology, mu_out_pa_s, slope_out_pa_s_m, True)


@njit(cache=True, nogil=True)
def _film_viscosity(mu_pa_s, u_m_s, h_m, p_pa, rheology, mu_out_pa_s, slope_out, with_slope):
    """film_viscosity's loop; with_slope: also d mu / d h into slope_out (else not written)."""
    alpha = rheology.pressure_viscosity_coefficient_1_pa
    thinning = rheology.shear_thinning
    if with_slope:
        slope_out[:, :] = 0.0
    if not thinning and alpha == 0.0:
        mu_out_pa_s[:, :] = mu_pa_s
        return
    n_s, n_c = h_m.shape
    speed = abs(u_m_s)
    ratio, exponent = rheology.cross_viscosity_ratio, rheology.cross_exponent
    shift = rheology.cross_temperature_shift
    rate_c0 = critical_shear_rate_1_s(mu_pa_s, rheology) if thinning else 1.0
    # Roelands' constants of this temperature, once (roelands_factor per node, unrolled).
    ln_ratio = math.log(mu_pa_s) - ROELANDS_LN_MU_INF
    pressure = alpha != 0.0 and ln_ratio > 0.0
    z = alpha * ROELANDS_P0_PA / ln_ratio if pressure else 0.0
    for i in range(n_s):
        for j in range(n_c):
            mu, rate_c = mu_pa_s, rate_c0
            if pressure and p_pa[i, j] > 0.0:
                ln_factor = ln_ratio * ((1.0 + p_pa[i, j] / ROELANDS_P0_PA) ** z - 1.0)
                mu = mu_pa_s * math.exp(ln_factor)
                rate_c = rate_c0 * math.exp(-shift * ln_factor)     # gamma_c ~ (1 / mu)^s
            if thinning:
                mu_0 = mu
                mu = cross_viscosity_pa_s(mu, speed / max(h_m[i, j], H_FLOOR_M), rate_c, ratio,
                                          exponent)
                if with_slope and h_m[i, j] > H_FLOOR_M and speed > 0.0:
                    # x = (gamma / gamma_c)^m with gamma = |u| / h: d x / d h = -m x / h.
                    x = (speed / h_m[i, j] / rate_c) ** exponent
                    slope_out[i, j] = mu_0 * (1.0 - ratio) * exponent * x / (
                        h_m[i, j] * (1.0 + x) * (1.0 + x))
            mu_out_pa_s[i, j] = mu


def newtonian_rheology(alpha_1_pa=0.0):
    """Return the FilmRheology of a Newtonian oil, with Roelands alpha_1_pa (0: off)."""
    return FilmRheology(False, 1.0, 1.0, 1.0, 1.0, 0.0, float(alpha_1_pa))


def fit_cross_critical_shear_rate_1_s(mu_0_pa_s, hths_pa_s, ratio, exponent,
                                      shear_rate_1_s=HTHS_SHEAR_RATE_1_S):
    """
    Return the critical shear rate [1/s] at which Cross gives hths_pa_s at shear_rate_1_s.

    mu_0 (r + (1 - r) / (1 + x)) = HTHS with x = (gamma / gamma_c)^m has the closed
    form x = (1 - r) mu_0 / (HTHS - r mu_0) - 1, which needs r mu_0 < HTHS < mu_0.
    """
    if not (ratio * mu_0_pa_s < hths_pa_s < mu_0_pa_s):
        raise ValueError(
            f'HTHS {hths_pa_s * 1e3:g} mPa s must lie between the high-shear limit '
            f'{ratio * mu_0_pa_s * 1e3:.4g} mPa s (cross_viscosity_ratio {ratio:g} times) and '
            f'the low-shear viscosity {mu_0_pa_s * 1e3:.4g} mPa s at {HTHS_TEMPERATURE_C:g} degC')
    x = (1.0 - ratio) * mu_0_pa_s / (hths_pa_s - ratio * mu_0_pa_s) - 1.0
    return shear_rate_1_s / x ** (1.0 / exponent)


def cross_rheology(oil, hths_mpa_s, ratio, exponent, temperature_shift, alpha_1_pa=0.0):
    """
    Return the FilmRheology of a multigrade: Cross fitted to its HTHS [mPa s] at 150 degC.

    The low-shear curve is the VogelOil oil; HTHS fixes the critical shear rate at
    150 degC; ratio, exponent and temperature_shift are what a datasheet cannot fix.
    """
    mu_150 = float(oil.viscosity_pa_s(HTHS_TEMPERATURE_C))
    rate_c = fit_cross_critical_shear_rate_1_s(mu_150, hths_mpa_s * 1e-3, ratio, exponent)
    return FilmRheology(True, float(ratio), float(exponent), float(rate_c), mu_150,
                        float(temperature_shift), float(alpha_1_pa))


@dataclass(frozen=True)
class FilmOil:
    """An oil as the stepper takes it: the low-shear VogelOil and its FilmRheology."""

    vogel: VogelOil
    rheology: FilmRheology

    @property
    def shear_thinning(self):
        """Tell whether Cross shear thinning is on (a multigrade)."""
        return bool(self.rheology.shear_thinning)
