"""
Cylinder pressure over the 720 deg cycle: a single-zone model and a measured trace.

Single zone (phi = 360 is firing TDC): intake stroke [0, 180) at the intake pressure,
closed charge [180, 540) compressed and expanded with polytropic index n and heated by a
Wiebe release, exhaust stroke [540, 720) at the exhaust pressure (blow-down at 540 is a
jump). With n as the ratio of heat capacities the first law dp = ((n-1) dQ - n p dV) / V
integrates exactly to

    p V^n = p_0 V_0^n + (n - 1) * integral of V^(n-1) dQ,

so only the heat-release integral is tabulated (0.05 deg trapezoid, once per model); with
no heat release the closed phase is exactly the polytropic p V^n = const.
"""

import csv
import math

import numpy as np

from skirt_ros.core.kinematics import SliderCrank

TABLE_STEP_DEG = 0.05
INTAKE_END_DEG, EXHAUST_START_DEG = 180.0, 540.0


def wiebe_burned_fraction(crank_angle_deg, start_deg, duration_deg, a, m):
    """Wiebe burned fraction 1 - exp(-a ((phi - start) / duration)^(m + 1)), 0 before start."""
    z = np.clip((np.asarray(crank_angle_deg, dtype=float) - start_deg) / duration_deg, 0.0,
                None)
    return 1.0 - np.exp(-a * z ** (m + 1.0))


class CylinderPressureModel:
    """Single-zone cylinder pressure with Wiebe heat release; pressure_pa(crank_angle_deg)."""

    def __init__(self, engine_cfg, pressure_model_cfg):
        self.engine = engine_cfg
        self.cfg = pressure_model_cfg
        self._crank = SliderCrank.from_engine(engine_cfg)
        self.clearance_volume_m3 = engine_cfg.displacement_m3 / (engine_cfg.compression_ratio -
                                                                 1.0)
        n = pressure_model_cfg.polytropic_index
        self._phi_deg = np.arange(INTAKE_END_DEG, EXHAUST_START_DEG + 0.5 * TABLE_STEP_DEG,
                                  TABLE_STEP_DEG)
        volume = self.volume_m3(self._phi_deg)
        heat = pressure_model_cfg.heat_release_j * wiebe_burned_fraction(
            self._phi_deg, pressure_model_cfg.combustion_start_deg,
            pressure_model_cfg.combustion_duration_deg, pressure_model_cfg.wiebe_a,
            pressure_model_cfg.wiebe_m)
        v_pow = volume ** (n - 1.0)
        increments = 0.5 * (v_pow[1:] + v_pow[:-1]) * np.diff(heat)
        self._heat_integral = np.concatenate([[0.0], np.cumsum(increments)]) * (n - 1.0)
        self._p0_v0n = pressure_model_cfg.intake_pressure_pa * volume[0] ** n

    def volume_m3(self, crank_angle_deg):
        """Cylinder volume V_c + pi R^2 x(phi) [m^3]."""
        x = self._crank.x_m(np.radians(crank_angle_deg))
        return self.clearance_volume_m3 + self.engine.piston_area_m2 * x

    def pressure_pa(self, crank_angle_deg):
        """Cylinder pressure [Pa] at crank angle(s) [deg], 720-periodic."""
        phi = np.mod(np.asarray(crank_angle_deg, dtype=float), 720.0)
        closed = (phi >= INTAKE_END_DEG) & (phi < EXHAUST_START_DEG)
        pv_n = self._p0_v0n + np.interp(phi, self._phi_deg, self._heat_integral)
        p_closed = pv_n / self.volume_m3(phi) ** self.cfg.polytropic_index
        p = np.where(closed, p_closed, np.where(phi < INTAKE_END_DEG,
                                                self.cfg.intake_pressure_pa,
                                                self.cfg.exhaust_pressure_pa))
        return float(p) if p.ndim == 0 else p

    def gas_temperature_k(self, crank_angle_deg):
        """
        Mean gas temperature [K] of the closed charge, T_in p V / (p_0 V_0) (ideal gas).

        Outside the closed phase: the intake temperature on intake, the end-of-expansion
        temperature on exhaust (a rough figure, for display only).
        """
        phi = np.mod(np.asarray(crank_angle_deg, dtype=float), 720.0)
        v0 = self.volume_m3(INTAKE_END_DEG)
        scale = self.cfg.intake_temperature_k / (self.cfg.intake_pressure_pa * v0)
        phi_eval = np.where(phi < INTAKE_END_DEG, INTAKE_END_DEG,
                            np.minimum(phi, EXHAUST_START_DEG - 1e-9))
        t = scale * self.pressure_pa(phi_eval) * self.volume_m3(phi_eval)
        return float(t) if np.ndim(t) == 0 else t


class PressureTrace:
    """A measured cylinder-pressure trace, linearly interpolated and 720-periodic."""

    def __init__(self, crank_angle_deg, pressure_pa, source='trace'):
        phi = np.asarray(crank_angle_deg, dtype=float)
        p = np.asarray(pressure_pa, dtype=float)
        if phi.ndim != 1 or phi.shape != p.shape or phi.size < 2:
            raise ValueError(f'{source}: need at least 2 rows of (crank angle deg, pressure Pa),'
                             f' got {phi.size}')
        if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(p))):
            row = int(np.flatnonzero(~(np.isfinite(phi) & np.isfinite(p)))[0])
            raise ValueError(f'{source}: row {row + 1} is not finite '
                             f'({phi[row]:g} deg, {p[row]:g} Pa)')
        if np.any(np.diff(phi) <= 0.0):
            row = int(np.flatnonzero(np.diff(phi) <= 0.0)[0]) + 1
            raise ValueError(f'{source}: crank angles must increase strictly; row {row + 1} '
                             f'({phi[row]:g} deg) follows {phi[row - 1]:g} deg')
        if phi[-1] - phi[0] >= 720.0:
            raise ValueError(f'{source}: crank angles must span less than one 720 deg cycle, '
                             f'got {phi[0]:g} to {phi[-1]:g} deg')
        if np.any(p < 0.0):
            row = int(np.flatnonzero(p < 0.0)[0])
            raise ValueError(f'{source}: pressure must be >= 0 Pa; row {row + 1} has '
                             f'{p[row]:g} Pa')
        self.crank_angle_deg = phi
        self.pressure_values_pa = p
        self.source = source

    @classmethod
    def from_csv(cls, path):
        """Read two columns (crank angle deg, pressure Pa); a header line is allowed."""
        rows = []
        try:
            with open(path, newline='') as handle:
                for number, row in enumerate(csv.reader(handle), start=1):
                    if not row or all(not cell.strip() for cell in row):
                        continue
                    try:
                        values = [float(cell) for cell in row[:2]]
                        if len(values) < 2:
                            raise ValueError
                    except ValueError:
                        if not rows and number == 1:
                            continue  # header line
                        raise ValueError(f'{path}:{number}: expected two numbers (crank '
                                         f'angle deg, pressure Pa), got {row!r}') from None
                    rows.append(values)
        except (UnicodeDecodeError, csv.Error) as err:
            raise ValueError(f'{path}: not a text CSV of (crank angle deg, pressure Pa): '
                             f'{err}') from None
        data = np.array(rows, dtype=float).reshape(-1, 2)
        return cls(data[:, 0], data[:, 1], source=str(path))

    def pressure_pa(self, crank_angle_deg):
        """Cylinder pressure [Pa] at crank angle(s) [deg], periodic linear interpolation."""
        phi = np.mod(np.asarray(crank_angle_deg, dtype=float), 720.0)
        p = np.interp(phi, self.crank_angle_deg, self.pressure_values_pa, period=720.0)
        return float(p) if p.ndim == 0 else p


# Below this peak a cylinder pressure trace is not in Pa (bar or MPa: peak 1-300 bar).
PLAUSIBLE_PEAK_MIN_PA = 1e4
# A trace whose crank angles span less than this is in radians (a cycle is 4 pi rad).
PLAUSIBLE_SPAN_MIN_DEG = 4.0 * math.pi + 1e-9


def trace_unit_warnings(trace):
    """Return a warning per implausible unit of a trace: pressure not in Pa, angle in rad."""
    out = []
    peak = float(np.max(trace.pressure_values_pa))
    if peak < PLAUSIBLE_PEAK_MIN_PA:
        out.append(f'{trace.source}: peak pressure {peak:g} Pa is below '
                   f'{PLAUSIBLE_PEAK_MIN_PA:g} Pa; the column must be in Pa (bar x 1e5, '
                   'MPa x 1e6)')
    span = float(trace.crank_angle_deg[-1] - trace.crank_angle_deg[0])
    if span <= PLAUSIBLE_SPAN_MIN_DEG:
        out.append(f'{trace.source}: crank angles span {span:g} deg, less than 4 pi; the '
                   'column must be in deg, not rad')
    return out


def peak_pressure(model, resolution_deg=0.05):
    """Return (peak pressure [Pa], its crank angle [deg]) of a model over the cycle."""
    phi = np.arange(0.0, 720.0, resolution_deg)
    p = model.pressure_pa(phi)
    k = int(np.argmax(p))
    return float(p[k]), float(phi[k])
