"""Issue 14: the stepper never diverges silently (guards, recovery, clear failure, gaps)."""

import json

import numpy as np
import pytest

from skirt_ros.cli.main import main
from skirt_ros.core import guards
from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

COARSE = {'grid.n_axial': 12, 'grid.n_circumferential': 6}


def coarse(**extra):
    """Return a coarse config (12 x 6 nodes per land) with extra overrides."""
    return SimConfig.from_flat({**COARSE, **extra})


def state_of(sim):
    """Return the eccentricities and rates a step leaves (the start of the next one)."""
    return np.concatenate([sim.e, sim.e_rate])


def test_a_large_advance_equals_steps_of_at_most_step_deg():
    """A 300 deg advance is cut into 5 deg pieces with the pressure interpolated linearly."""
    cfg = coarse()
    model = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    p0, p1 = float(model.pressure_pa(0.0)), float(model.pressure_pa(300.0))
    one = Simulation(cfg)
    one.step(0.0, p0, 1000.0)
    jump = one.step(300.0, p1, 1000.0)
    many = Simulation(cfg)
    many.step(0.0, p0, 1000.0)
    for k in range(1, 61):
        last = many.step(5.0 * k, p0 + (p1 - p0) * (k / 60), 1000.0)
    assert jump.converged and jump.failure_reason == ''
    np.testing.assert_array_equal(state_of(one), state_of(many))
    assert jump.friction_force_n == last.friction_force_n
    assert jump.moft_m == last.moft_m


def test_an_advance_past_the_wrap_closes_the_cycle_and_stays_physical():
    """606 deg in one call from 400 deg: the cycle closes at the wrap, the state is physical."""
    cfg = coarse()
    model = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    sim = Simulation(cfg)
    for phi in np.arange(0.0, 405.0, 5.0):
        sim.step(phi, float(model.pressure_pa(phi)), 1000.0)
    after = sim.step(286.0, float(model.pressure_pa(286.0)), 1000.0)   # 400 -> 1006 = 286
    assert sim.pop_cycle_summary() is not None and after.cycle == 1
    assert after.converged and after.moft_m > guards.min_film_m(cfg.contact)
    assert abs(after.eccentricity_top_m) < cfg.piston.radial_clearance_m + sim.profile_m[0]


def test_an_impossible_load_fails_clearly_and_never_carries_on():
    """
    A 2 GPa cylinder pressure (500 x the firing peak) cannot be carried by any film.

    The step reports converged = False with a reason, and the stepper keeps its
    last good state. The next step still sees the spike (its sub-steps
    interpolate from that sample), the one after starts from the held good
    state and converges.
    """
    cfg = coarse()
    model = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    sim = Simulation(cfg)
    for phi in np.arange(300.0, 365.0, 5.0):
        good = sim.step(phi, float(model.pressure_pa(phi)), 1000.0)
    before = state_of(sim)
    bad = sim.step(365.0, 2e9, 1000.0)
    assert not bad.converged and bad.failure_reason
    np.testing.assert_array_equal(state_of(sim), before)
    assert bad.moft_m == good.moft_m      # the last good fields, flagged, not the failed ones
    assert 'waviness flattened' in bad.failure_reason
    sim.step(370.0, float(model.pressure_pa(370.0)), 1000.0)
    np.testing.assert_array_equal(state_of(sim)[:2], before[:2])
    after = sim.step(375.0, float(model.pressure_pa(375.0)), 1000.0)
    assert after.converged and after.moft_m > guards.min_film_m(cfg.contact)
    assert sim.failed_steps == 2


def test_a_cycle_with_a_failed_step_is_not_periodic_nor_a_reference():
    """A cycle with a failed step is not periodic, and the next cycle has no residual."""
    cfg = coarse(**{'solver.step_deg': 10.0})
    model = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    sim = Simulation(cfg)
    summaries = []
    for cycle in range(3):
        for phi in np.arange(0.0, 720.0, 10.0):
            p = 2e9 if (cycle == 1 and phi == 370.0) else float(model.pressure_pa(phi))
            sim.step(phi, p, 1000.0)
        sim.close_cycle()
        summaries.append(sim.pop_cycle_summary())
        if cycle == 1:
            assert 'failed steps' in sim.cycle_failure_reason
    assert not summaries[1].periodic
    assert np.isnan(summaries[2].periodic_residual)   # compared with no bad cycle


def test_guard_names_a_film_below_the_bound():
    """A state with negative film (issue 14's runaway) is refused, with the film in the text."""
    cfg = coarse()
    sim = Simulation(cfg)
    model = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    r = sim.step(0.0, float(model.pressure_pa(0.0)), 1000.0)
    min_film = guards.min_film_m(cfg.contact)
    limits = guards.eccentricity_limits_m(cfg.piston.radial_clearance_m, sim.profile_m,
                                          sim.elastic_m, min_film)
    assert limits[0] == pytest.approx(cfg.piston.radial_clearance_m + sim.profile_m[0] - min_film)
    good = guards.Figures(
        moft_m=r.moft_m, max_hydrodynamic_pressure_pa=r.max_hydrodynamic_pressure_pa,
        max_contact_pressure_pa=r.max_contact_pressure_pa, contact_load_n=r.contact_load_n,
        normal_load_n=0.0, eccentricity_top_m=r.eccentricity_top_m,
        eccentricity_bottom_m=r.eccentricity_bottom_m, piston_speed_m_s=r.piston_speed_m_s,
        friction_force_n=r.friction_force_n, contact_friction_force_n=0.0,
        couette_friction_force_n=-r.piston_speed_m_s)
    kwargs = {'min_film': min_film, 'e_limits': limits,
              'skirt_length_m': cfg.piston.skirt_length_m,
              'land_area_m2': sim.grid.land_area_m2}
    assert guards.failure_reason(good, **kwargs) == ''
    assert 'film -0.086 um below' in guards.failure_reason(good._replace(moft_m=-0.086e-6),
                                                           **kwargs)
    outside = good._replace(eccentricity_bottom_m=1.2 * limits[1])
    assert 'eccentricity' in guards.failure_reason(outside, **kwargs)
    assert 'non-finite' in guards.failure_reason(good._replace(normal_load_n=np.nan), **kwargs)
    along = good._replace(couette_friction_force_n=r.piston_speed_m_s)
    assert 'Couette' in guards.failure_reason(along, **kwargs)


@pytest.mark.parametrize('skirt', [['--rigid'], ['--set', 'elastic.enabled=true']])
@pytest.mark.parametrize('overrides', [
    ['--oil', 'SAE-50', '--set', 'piston.profile.rise_m=0'],
    ['--set', 'engine.pin_offset_m=0'],
    ['--oil', 'SAE-20', '--rpm', '4000', '--set', 'piston.profile.rise_m=5e-6'],
])
def test_the_issue_reproducers_end_periodic_on_a_coarse_grid(overrides, skirt, tmp_path, capsys):
    """The three commands of issue 14 (coarse grid), rigid and elastic: periodic, exit 0."""
    out = tmp_path / 'x.json'
    argv = ['sim', '--until-periodic', '--quiet', '--json', str(out),
            '--set', 'grid.n_axial=15', '--set', 'grid.n_circumferential=6'] + overrides + skirt
    assert main(argv) == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data['converged'] and data['failure_reason'] == '' and data['failed_steps'] == 0
    assert min(data['last_cycle']['moft_m']) > 0.0
    assert data['cycles'][-1]['fmep_pa'] > 0.0


def test_a_failed_run_exits_1_with_one_line(tmp_path, capsys):
    """A design without a physical state: exit 1 and a one-line reason, no traceback."""
    argv = ['sim', '--cycles', '1', '--quiet', '--rigid', '--set', 'grid.n_axial=8',
            '--set', 'grid.n_circumferential=5', '--set', 'solver.step_deg=10',
            '--set', 'pressure_model.heat_release_j=100000']
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert len(err) == 1 and err[0].startswith('skirt sim: failed after 1 cycles:')


def test_run_cycles_reports_the_failure_reason():
    """run_cycles carries the failed steps and the cycle's reason."""
    cfg = coarse(**{'solver.step_deg': 10.0, 'pressure_model.heat_release_j': 100000.0})
    run = run_cycles(cfg, CylinderPressureModel(cfg.engine, cfg.pressure_model), cycles=1)
    assert run.failed_steps > 0 and 'failed steps' in run.failure_reason
    assert not run.converged


def test_the_study_marks_a_failed_case_with_its_reason(tmp_path, capsys):
    """A study case the stepper fails is reported by name with the reason, and not cached."""
    argv = ['study', 'oils', '--oils', 'SAE-30', '--rigid', '--set', 'grid.n_axial=8',
            '--set', 'grid.n_circumferential=5', '--set', 'solver.step_deg=20', '--cycles', '1',
            '--set', 'pressure_model.heat_release_j=100000', '--out', str(tmp_path / 'out'),
            '--jobs', '1', '--quiet']
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert '1 of 1 cases failed: SAE-30: solver failed:' in err and 'failed steps' in err
    assert not list((tmp_path / 'out').glob('cache/*.json'))
