"""The coupled stepper: static balance, equality of runs, cycle bookkeeping, bad input."""

import math

import numpy as np
import pytest

from skirt_ros.core import dynamics
from skirt_ros.core.config import SimConfig
from skirt_ros.core.kinematics import omega_rad_s
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.rheology import oil_temperature_c
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

SMALL = {'grid.n_axial': 10, 'grid.n_circumferential': 6, 'solver.step_deg': 10.0}


def small_config(**extra):
    """Return a coarse config: a small grid and 10 deg steps keep these tests fast."""
    return SimConfig.from_flat({**SMALL, **extra})


def run_steps(sim, n, pressure, speed_rpm=1000.0):
    """Step n times from 0 deg; return the results."""
    step = sim.config.solver.step_deg
    return [sim.step(k * step, float(pressure.pressure_pa(k * step)), speed_rpm)
            for k in range(n)]


@pytest.mark.parametrize('n_steps', [30, 80])
def test_massless_piston_is_in_static_balance(n_steps):
    """With m_p = m_a = I_p = 0 the film, contact and friction balance F and M exactly."""
    cfg = SimConfig.from_flat({'grid.n_axial': 12, 'grid.n_circumferential': 8,
                               'solver.substeps': 1, 'solver.firing_window_deg': [],
                               'solver.eccentricity_tolerance': 1e-6,
                               'piston.mass_kg': 0.0, 'piston.pin_mass_kg': 0.0,
                               'piston.rotary_inertia_kg_m2': 0.0})
    sim = Simulation(cfg)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    # On the intake stroke (150 deg) and just after firing TDC (400 deg, with contact).
    r = run_steps(sim, n_steps, pressure)[-1]
    phi = math.radians(r.crank_angle_deg)
    kin = sim.crank.state(phi, omega_rad_s(r.speed_rpm))
    ext = dynamics.external_force_moment(kin, dynamics.gas_force_n(r.cylinder_pressure_pa,
                                                                   cfg.engine),
                                         cfg.engine, cfg.piston)
    total = r.hydrodynamic_pressure_pa + r.contact_pressure_pa
    f_s = np.sum(sim.w_force * total)
    m_s = np.sum(sim.w_moment * total)
    _, f_tan, m_f, _, _ = sim._friction(r.hydrodynamic_pressure_pa, r.fill_fraction,
                                        r.film_thickness_m, r.contact_pressure_pa,
                                        r.viscosity_pa_s, -r.piston_speed_m_s,
                                        r.piston_speed_m_s, float(kin.conrod_angle_rad))
    assert r.converged
    # Friction enters the balance lagged by one Newton iteration: allow its last change.
    assert abs(ext.force_n + f_s + f_tan) <= 1e-3 * (abs(ext.force_n) + abs(f_s))
    assert abs(ext.moment_nm + m_s + m_f) <= 1e-3 * (abs(ext.moment_nm) + abs(m_s))


def test_two_identical_runs_give_identical_steps():
    """Check the stepper is deterministic: same inputs, same outputs to the last bit."""
    cfg = small_config()
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    a = run_steps(Simulation(cfg), 30, pressure)
    b = run_steps(Simulation(cfg), 30, pressure)
    for ra, rb in zip(a, b):
        assert ra.friction_force_n == rb.friction_force_n
        np.testing.assert_array_equal(ra.hydrodynamic_pressure_pa, rb.hydrodynamic_pressure_pa)


def test_kernel_kinematics_and_oil_equal_the_python_path():
    """
    A step's kinematics, side force and oil (from the kernel) equal the Python path's.

    Bit for bit: the slider-crank, oil temperature, Vogel viscosity and external
    loads at its crank angle, in and outside the firing window's sub-steps.
    """
    cfg = small_config(**{'solver.firing_window_deg': [350.0, 450.0]})
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    sim = Simulation(cfg)
    for r in run_steps(sim, 72, pressure, speed_rpm=3700.0):
        kin = sim.crank.state(math.radians(r.crank_angle_deg), omega_rad_s(r.speed_rpm))
        temp_c = oil_temperature_c(float(kin.x_m), cfg.engine.stroke_m,
                                   cfg.thermal.liner_temperature_tdc_c,
                                   cfg.thermal.liner_temperature_bdc_c)
        ext = dynamics.external_force_moment(
            kin, dynamics.gas_force_n(r.cylinder_pressure_pa, cfg.engine), cfg.engine,
            cfg.piston, r.friction_force_n)
        assert (r.piston_speed_m_s, r.oil_temperature_c, r.viscosity_pa_s, r.side_force_n) == (
            float(kin.piston_speed_m_s), temp_c, float(sim.oil.viscosity_pa_s(temp_c)),
            ext.side_force_n), r.crank_angle_deg
        assert r.power_loss_w == -r.friction_force_n * r.piston_speed_m_s


def test_cycle_summary_integrates_the_steps():
    """FMEP equals friction work / V_d, and cycles are counted at the 720 deg wrap."""
    cfg = small_config()
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    result = run_cycles(cfg, pressure, cycles=2)
    assert [c.cycle for c in result.cycles] == [0, 1]
    c = result.cycles[-1]
    assert c.fmep_pa == pytest.approx(c.friction_work_j / cfg.engine.displacement_m3)
    steps = result.last_cycle
    assert len(steps) == cfg.solver.steps_per_cycle
    assert all(s.cycle == 1 for s in steps)
    assert c.min_moft_m == pytest.approx(min(s.moft_m for s in steps))
    power = np.array([s.power_loss_w for s in steps])
    assert c.mean_power_loss_w == pytest.approx(power.mean())
    # Friction opposes the motion: the loss is positive on average and FMEP > 0.
    assert c.fmep_pa > 0 and c.mean_power_loss_w > 0


def test_fields_obey_complementarity_and_bounds():
    """Every published field: p >= 0, 0 <= fill <= 1, p (1 - fill) = 0, h > 0."""
    cfg = SimConfig.from_flat({'grid.n_axial': 12, 'grid.n_circumferential': 8})
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    # Through firing TDC, where the skirt touches the bore.
    for r in run_steps(Simulation(cfg), 90, pressure):
        p, fill = r.hydrodynamic_pressure_pa, r.fill_fraction
        assert np.all(p >= -1e-6 * max(p.max(), 1.0))
        assert np.all((fill >= 0) & (fill <= 1 + 1e-9))
        assert np.all(np.abs(p * (1 - fill)) <= 1e-6 * max(p.max(), 1.0))
        assert r.moft_m > 0 and np.isfinite(r.friction_force_n)


def test_bad_step_input_is_refused_with_the_value():
    """Refuse NaN pressure or a non-positive speed with a ValueError naming the values."""
    sim = Simulation(small_config())
    with pytest.raises(ValueError, match='speed'):
        sim.step(0.0, 1e5, 0.0)
    with pytest.raises(ValueError, match='nan'):
        sim.step(0.0, float('nan'), 1000.0)


def test_a_hard_step_is_recovered_or_flagged_never_raised():
    """A 30 MPa pressure spike at firing TDC: the stepper returns finite values or a flag."""
    cfg = SimConfig.from_flat({'grid.n_axial': 12, 'grid.n_circumferential': 8,
                               'solver.substeps': 1, 'solver.firing_window_deg': [],
                               'solver.max_iterations': 8})
    sim = Simulation(cfg)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    results = [sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
               for phi in np.arange(300.0, 360.0, 5.0)]
    results += [sim.step(phi, 30e6, 1000.0) for phi in (360.0, 365.0)]
    results += [sim.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
                for phi in np.arange(370.0, 420.0, 5.0)]
    for r in results:
        finite = all(np.isfinite(getattr(r, k)) for k in (
            'friction_force_n', 'moft_m', 'eccentricity_top_m', 'power_loss_w'))
        assert finite or not r.converged
    assert results[-1].converged


def test_steps_in_the_firing_window_are_sub_stepped():
    """Steps that overlap (340, 480) deg take firing_substeps; the others take substeps."""
    sim = Simulation(SimConfig.from_flat({'solver.substeps': 1, 'solver.firing_substeps': 5,
                                          'solver.firing_window_deg': [340.0, 480.0]}))
    assert sim._substeps(330.0, 5.0) == 1        # (330, 335]
    assert sim._substeps(335.0, 5.0) == 1        # (335, 340] only touches the window
    assert sim._substeps(340.0, 5.0) == 5
    assert sim._substeps(475.0, 5.0) == 5
    assert sim._substeps(480.0, 5.0) == 1
    wrap = Simulation(SimConfig.from_flat({'solver.firing_window_deg': [700.0, 720.0],
                                           'solver.firing_substeps': 5}))
    assert wrap._substeps(715.0, 5.0) == 5        # (715, 720]: the last step of the cycle
    assert wrap._substeps(0.0, 5.0) == 1
    early = Simulation(SimConfig.from_flat({'solver.firing_window_deg': [0.0, 10.0],
                                            'solver.firing_substeps': 5}))
    assert early._substeps(715.0, 5.0) == 1       # (715, 720] = (-5, 0]
    assert early._substeps(0.0, 5.0) == 5


def test_periodic_residual_compares_the_same_crank_angles():
    """A first cycle that starts mid-way still gives the next cycle a residual."""
    cfg = small_config()
    sim = Simulation(cfg)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    for phi in list(np.arange(400.0, 720.0, 10.0)) + list(np.arange(0.0, 730.0, 10.0)):
        sim.step(phi % 720.0, float(pressure.pressure_pa(phi % 720.0)), 1000.0)
        summary = sim.pop_cycle_summary()
        if summary is not None and summary.cycle == 1:
            assert np.isfinite(summary.periodic_residual)
            assert summary.periodic_residual > 0.0
            return
    pytest.fail('cycle 1 was not closed')


def test_superposition_steps_agree_with_exact_land_solves():
    """Newton steps taken from superposed fields save land solves and move a cycle < 0.5 %."""
    flat = {'grid.n_axial': 16, 'grid.n_circumferential': 6}
    cycles, factorizations = {}, {}
    for superposition in (True, False):
        cfg = SimConfig.from_flat({**flat, 'solver.superposition_steps': superposition})
        sim = Simulation(cfg)
        pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
        cycles[superposition] = run_cycles(cfg, pressure, cycles=2, simulation=sim).cycles[-1]
        factorizations[superposition] = sim.solver_work().factorizations
    # The peak pressure is the maximum of one node over the cycle: the most sensitive.
    for name, rel in (('fmep_pa', 1e-3), ('min_moft_m', 1e-3), ('mean_power_loss_w', 1e-3),
                      ('max_hydrodynamic_pressure_pa', 5e-3)):
        assert getattr(cycles[True], name) == pytest.approx(getattr(cycles[False], name),
                                                            rel=rel), name
    assert factorizations[True] < 0.95 * factorizations[False]
