"""
Waviness contact pressure where the film is thinner than the wave height (MODEL 6).

delta = Omega - h where h < Omega, else 0. Both models give pressure_pa(h) and
pressure_and_derivative(h) -> (p_c, dp_c/dh); dp_c/dh <= 0 and exactly 0 where h >= Omega.

The general correlation is read with x a length (x = P_c L_w / E'):

    delta = x [-0.635 ln(x / (4 Omega)) + 1.0556],   P_c = x E' / L_w.

As MODEL writes it (ln(x L_w / (4 Omega))) the log argument has units of length; reading x
as dimensionless (P_c = x E') instead puts x L_w everywhere, which is the same equation in
x L_w. Either way only E' / L_w matters. delta(x) rises to its maximum 4.93 Omega at
x = 7.76 Omega; beyond DELTA_CAP_FRAC * Omega (reached only by h < 0 in a solver
iterate) P_c is continued linearly so Newton steps stay finite.
"""

from numba import njit
import numpy as np

ZHU_CHENG_COEFFICIENT_PA = 5.464e13
ZHU_CHENG_EXPONENT = 1.0552
_A, _B = 1.0556, 0.635
DELTA_CAP_FRAC = 4.0


def _delta_m(h_m, wave_height_m):
    return np.maximum(wave_height_m - np.asarray(h_m, dtype=float), 0.0)


@njit(cache=True)
def _zhu_cheng(h_m, wave_height_m):
    """P_c and dP_c/dh of the Zhu-Cheng fit, node by node (the stepper calls it per trial)."""
    p = np.zeros(h_m.shape)
    dp_dh = np.zeros(h_m.shape)
    flat_h, flat_p, flat_d = h_m.ravel(), p.ravel(), dp_dh.ravel()
    for m in range(flat_h.size):
        delta = wave_height_m - flat_h[m]
        if delta > 0.0:
            flat_p[m] = ZHU_CHENG_COEFFICIENT_PA * delta ** ZHU_CHENG_EXPONENT
            flat_d[m] = -ZHU_CHENG_COEFFICIENT_PA * ZHU_CHENG_EXPONENT * \
                delta ** (ZHU_CHENG_EXPONENT - 1.0)
    return p, dp_dh


class ZhuChengContact:
    """Zhu and Cheng's fit for an aluminium skirt: P_c = 5.464e13 delta^1.0552 [Pa, m]."""

    def __init__(self, wave_height_m):
        if not wave_height_m > 0.0:
            raise ValueError(f'contact.wave_height_m = {wave_height_m!r}: must be > 0 m')
        self.wave_height_m = float(wave_height_m)

    def pressure_pa(self, h_m):
        """Contact pressure [Pa] at film thickness h [m]."""
        return self.pressure_and_derivative(h_m)[0]

    def pressure_and_derivative(self, h_m):
        """Return (P_c [Pa], dP_c/dh [Pa/m]); the derivative is 0 where h >= Omega."""
        h = np.asarray(h_m, dtype=float)
        p, dp_dh = _zhu_cheng(np.ascontiguousarray(h).reshape(-1), self.wave_height_m)
        return p.reshape(h.shape), dp_dh.reshape(h.shape)


def correlation_delta_m(x_m, wave_height_m):
    """delta(x) of the general correlation, x = P_c L_w / E' [m]."""
    x = np.asarray(x_m, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        d = x * (_A - _B * np.log(x / (4.0 * wave_height_m)))
    return np.where(x > 0.0, d, 0.0)


def _ddelta_dx(x_m, wave_height_m):
    return _A - _B - _B * np.log(x_m / (4.0 * wave_height_m))


class GeneralWavinessContact:
    """General wavy-surface correlation, solved for x given delta (MODEL 6)."""

    def __init__(self, wave_height_m, wave_length_m, composite_modulus_pa):
        for name, value in (('contact.wave_height_m', wave_height_m),
                            ('contact.wave_length_m', wave_length_m),
                            ('contact.composite_modulus_pa', composite_modulus_pa)):
            if not value > 0.0:
                raise ValueError(f'{name} = {value!r}: must be > 0')
        self.wave_height_m = float(wave_height_m)
        self.stiffness_pa_m = float(composite_modulus_pa) / float(wave_length_m)  # E'/L_w
        # Table of the monotone branch x in (0, x_cap], for the Newton start in log-log.
        x_peak = 4.0 * self.wave_height_m * np.exp((_A - _B) / _B)
        self._x_table = np.geomspace(1e-16 * self.wave_height_m, x_peak, 400)
        self._ln_x = np.log(self._x_table)
        self._ln_delta = np.log(correlation_delta_m(self._x_table, self.wave_height_m))
        self._delta_cap = DELTA_CAP_FRAC * self.wave_height_m
        self._x_cap = float(self.solve_x_m(self._delta_cap))
        self._slope_cap = 1.0 / float(_ddelta_dx(self._x_cap, self.wave_height_m))

    def solve_x_m(self, delta_m):
        """Return x [m] with delta(x) = delta, 0 <= delta <= the branch maximum (vectorised)."""
        delta = np.asarray(delta_m, dtype=float)
        x = np.zeros_like(delta)
        positive = delta > 0.0
        if not np.any(positive):
            return x
        d = delta[positive]
        # log-log interpolation (extrapolated linearly below the table) then Newton:
        # from within ~1e-4 of the root, three steps reach round-off.
        slope0 = (self._ln_x[1] - self._ln_x[0]) / (self._ln_delta[1] - self._ln_delta[0])
        ln_d = np.log(d)
        guess = np.where(ln_d < self._ln_delta[0],
                         self._ln_x[0] + slope0 * (ln_d - self._ln_delta[0]),
                         np.interp(ln_d, self._ln_delta, self._ln_x))
        xi = np.exp(guess)
        x_hi = self._x_table[-1]
        for _ in range(4):
            step = (correlation_delta_m(xi, self.wave_height_m) - d) / \
                _ddelta_dx(xi, self.wave_height_m)
            xi = np.clip(xi - step, 0.5 * xi, x_hi)
        x[positive] = xi
        return x

    def pressure_and_derivative(self, h_m):
        """Return (P_c [Pa], dP_c/dh [Pa/m]); the derivative is 0 where h >= Omega."""
        delta = _delta_m(h_m, self.wave_height_m)
        capped = delta > self._delta_cap
        x = self.solve_x_m(np.minimum(delta, self._delta_cap))
        x_safe = np.where(x > 0.0, x, self.wave_height_m)
        dx_ddelta = np.where(x > 0.0, 1.0 / _ddelta_dx(x_safe, self.wave_height_m), 0.0)
        x = np.where(capped, self._x_cap + self._slope_cap * (delta - self._delta_cap), x)
        dx_ddelta = np.where(capped, self._slope_cap, dx_ddelta)
        return self.stiffness_pa_m * x, -self.stiffness_pa_m * dx_ddelta

    def pressure_pa(self, h_m):
        """Contact pressure [Pa] at film thickness h [m]."""
        return self.pressure_and_derivative(h_m)[0]


def make_contact_model(contact_cfg):
    """Return the contact model named by contact.model of a ContactConfig."""
    if contact_cfg.model == 'zhu_cheng':
        return ZhuChengContact(contact_cfg.wave_height_m)
    if contact_cfg.model == 'general':
        return GeneralWavinessContact(contact_cfg.wave_height_m, contact_cfg.wave_length_m,
                                      contact_cfg.composite_modulus_pa)
    raise ValueError(f'contact.model = {contact_cfg.model!r}: must be one of zhu_cheng, general')
