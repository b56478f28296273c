"""Cylinder pressure: default peak, polytropic motored cycle, first-law ODE, periodicity, CSV."""

from dataclasses import replace
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from skirt_ros.core.config import SimConfig
from skirt_ros.core.kinematics import SliderCrank
from skirt_ros.core.pressure_model import (
    CylinderPressureModel, peak_pressure, PressureTrace, wiebe_burned_fraction)

CFG = SimConfig.from_flat({})


def model(**changes):
    return CylinderPressureModel(CFG.engine, replace(CFG.pressure_model, **changes))


def test_default_is_a_full_load_cycle_peaking_12_to_16_deg_after_firing_tdc():
    """Full load of a spark-ignition engine: IMEP 1.0-1.2 MPa, MBT peak 12-16 deg ATDC."""
    peak_pa, at_deg = peak_pressure(model())
    assert 5.4e6 < peak_pa < 5.9e6      # measured 5.65 MPa
    assert 371.0 <= at_deg <= 377.0     # measured 374.0 deg
    m = model()
    phi = np.arange(0.0, 720.0 + 0.01, 0.01)
    p, v = m.pressure_pa(phi), m.volume_m3(phi)
    imep_pa = np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(v)) / CFG.engine.displacement_m3
    assert 1.0e6 < imep_pa < 1.2e6      # measured 1.11 MPa


def test_motored_cycle_is_the_polytropic_law():
    motored = model(heat_release_j=0.0)
    phi = np.arange(180.0, 540.0, 0.7)
    engine = CFG.engine
    v_c = engine.displacement_m3 / (engine.compression_ratio - 1.0)
    x = SliderCrank(engine.crank_radius_m, engine.conrod_length_m,
                    engine.pin_offset_m).x_m(np.radians(phi))
    volume = v_c + engine.piston_area_m2 * x
    n, p_in = CFG.pressure_model.polytropic_index, CFG.pressure_model.intake_pressure_pa
    expected = p_in * (volume[0] / volume) ** n
    np.testing.assert_allclose(motored.pressure_pa(phi), expected, rtol=1e-12)
    # peak of the motored cycle: p_in * (V_bdc / V_tdc)^n, V_bdc / V_tdc ~ compression ratio
    assert peak_pressure(motored)[0] == pytest.approx(p_in * engine.compression_ratio ** n,
                                                      rel=2e-3)


def test_fired_cycle_solves_the_first_law_ode():
    fired = model()
    pm, engine = CFG.pressure_model, CFG.engine
    n = pm.polytropic_index
    crank = SliderCrank.from_engine(engine)

    def dp_dphi(phi_rad, p):
        phi_deg = math.degrees(phi_rad)
        state = crank.state(phi_rad, 1.0)   # omega = 1: speed is dx/dphi
        volume = fired.volume_m3(phi_deg)
        dv = engine.piston_area_m2 * float(state.piston_speed_m_s)
        h = 1e-4
        dq = pm.heat_release_j * (
            wiebe_burned_fraction(phi_deg + h, pm.combustion_start_deg,
                                  pm.combustion_duration_deg, pm.wiebe_a, pm.wiebe_m) -
            wiebe_burned_fraction(phi_deg - h, pm.combustion_start_deg,
                                  pm.combustion_duration_deg, pm.wiebe_a, pm.wiebe_m)) / \
            math.radians(2 * h)
        return ((n - 1.0) * dq - n * p[0] * dv) / volume

    phi_eval = np.radians(np.arange(180.0, 539.0, 3.0))
    sol = solve_ivp(dp_dphi, (phi_eval[0], phi_eval[-1]), [pm.intake_pressure_pa],
                    t_eval=phi_eval, rtol=1e-9, atol=1.0, max_step=math.radians(1.0))
    np.testing.assert_allclose(fired.pressure_pa(np.degrees(phi_eval)), sol.y[0], rtol=2e-5)


def test_open_strokes_and_periodicity():
    m = model()
    assert m.pressure_pa(90.0) == CFG.pressure_model.intake_pressure_pa
    assert m.pressure_pa(600.0) == CFG.pressure_model.exhaust_pressure_pa
    phi = np.linspace(0.0, 719.0, 97)
    np.testing.assert_allclose(m.pressure_pa(phi), m.pressure_pa(phi + 720.0), rtol=1e-13)
    np.testing.assert_allclose(m.pressure_pa(phi), m.pressure_pa(phi - 1440.0), rtol=1e-13)
    assert isinstance(m.pressure_pa(365.0), float)


def test_gas_temperature_starts_at_the_intake_temperature():
    m = model()
    assert m.gas_temperature_k(180.0) == pytest.approx(CFG.pressure_model.intake_temperature_k)
    assert 1000.0 < m.gas_temperature_k(375.0) < 2500.0


def test_trace_round_trips_through_csv_with_periodic_interpolation(tmp_path):
    path = tmp_path / 'trace.csv'
    path.write_text('crank_angle_deg,pressure_pa\n0,1e5\n360,4e6\n540,2e5\n')
    trace = PressureTrace.from_csv(path)
    assert trace.pressure_pa(180.0) == pytest.approx(0.5 * (1e5 + 4e6))
    assert trace.pressure_pa(360.0) == 4e6
    # between the last row (540) and the first (0 = 720), interpolation wraps round
    assert trace.pressure_pa(630.0) == pytest.approx(0.5 * (2e5 + 1e5))
    assert trace.pressure_pa(630.0 + 720.0) == trace.pressure_pa(630.0)


@pytest.mark.parametrize('text, message', [
    ('0,1e5\n10,1e5\n5,1e5\n', 'increase strictly; row 3'),
    ('0,1e5\n10,-3\n', 'must be >= 0 Pa; row 2'),
    ('0,1e5\n10,nan\n', 'row 2 is not finite (10 deg, nan Pa)'),
    ('angle,pressure\n0,1e5\n', 'at least 2 rows'),
    ('0,1e5\n10,abc\n', ':2: expected two numbers'),
    ('0,1e5\n720,1e5\n', 'less than one 720 deg cycle'),
])
def test_bad_traces_are_refused(tmp_path, text, message):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)):
        PressureTrace.from_csv(path)
