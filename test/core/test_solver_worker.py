"""The solver worker: never one step across a gap in the input; stale pressure flagged."""

import math

import numpy as np
import pytest

from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.sinks import Sink, SinkList
from skirt_ros.solver_process import InlineSolver
from skirt_ros.solver_worker import SolverWorker
from skirt_ros.stepping import CrankStepper, StepQueue, StepRequest

CONFIG = SimConfig.from_flat({'grid.n_axial': 10, 'grid.n_circumferential': 6})
RPM = 1000.0
NS_PER_DEG = 1e9 / (6.0 * RPM)
T0_NS = 10**9


class Recorder(Sink):
    """A sink that keeps (stamp, result) of every step and every summary."""

    def __init__(self, out):
        self.out = out

    def on_step(self, result, stamp_ns=None, film=True):
        self.out['results'].append((stamp_ns, result))

    def on_cycle(self, summary, stamp_ns=None):
        self.out['summaries'].append(summary)


def make_worker(config=CONFIG):
    """Return a worker whose results and errors land in lists (solve() runs it here)."""
    out = {'results': [], 'summaries': [], 'errors': []}
    worker = SolverWorker(InlineSolver(Simulation(config)), StepQueue(10, 144),
                          SinkList([Recorder(out)]), out['errors'].append)
    return worker, out


def request(k, pressure_pa=1e5, **kw):
    return StepRequest(k, 5.0 * (k % 144), T0_NS + round(5 * k * NS_PER_DEG), RPM,
                       pressure_pa, **kw)


def test_a_300_deg_gap_restarts_the_solver_instead_of_one_300_deg_step():
    # Issue 16: one 300 deg gap at 1000 rpm made the node integrate it as one step;
    # the state ran away (eccentricity 1e53 against a 20.5 um clearance) for good.
    pressure = CylinderPressureModel(CONFIG.engine, CONFIG.pressure_model)
    stepper = CrankStepper()
    worker, out = make_worker()
    requests = {}
    degrees = [d for d in range(0, 3 * 720) if not 400 < d <= 700]   # 0..400, 701..2159
    for d in degrees:
        t = T0_NS + round(d * NS_PER_DEG)
        ready = stepper.add_pressure(t, float(pressure.pressure_pa(d % 720)))
        ready += stepper.add_crank(t, float(d % 720), RPM)
        for r in ready:
            requests[r.stamp_ns] = r
            worker.solve(r)
    assert out['errors'] == []
    assert stepper.resyncs == 1 and worker.gaps_resumed == 1
    angles = [requests[stamp].crank_angle_deg for stamp, _ in out['results']]
    i_gap = angles.index(705.0)
    assert angles[i_gap - 1] == 400.0
    assert requests[out['results'][i_gap][0]].after_gap
    # the barrel profile lets e pass the clearance c a little; the runaway reached 1e53 m
    clearance = CONFIG.piston.radial_clearance_m
    for _, res in out['results']:
        assert res.converged, res.crank_angle_deg
        assert max(abs(res.eccentricity_top_m), abs(res.eccentricity_bottom_m)) < 2 * clearance
    # cycle 0 closed as a partial one at the gap; the next two cycles are whole
    assert [s.cycle for s in out['summaries']] == [0, 1, 2]
    full = out['summaries'][2]
    assert math.isfinite(full.fmep_pa) and 0 < full.fmep_pa < 1e5


def test_resume_after_gap_starts_afresh_and_keeps_the_cycle_count():
    # A resumed step equals the first step of a fresh Simulation at that angle.
    pressure = CylinderPressureModel(CONFIG.engine, CONFIG.pressure_model)
    resumed = Simulation(CONFIG)
    for k in range(41):
        resumed.step(5.0 * k, float(pressure.pressure_pa(5.0 * k)), RPM)
    fresh = Simulation(CONFIG)
    resumed.resume_after_gap()
    for phi in (500.0, 505.0, 510.0):
        a = resumed.step(phi, float(pressure.pressure_pa(phi)), RPM)
        b = fresh.step(phi, float(pressure.pressure_pa(phi)), RPM)
        for name in ('eccentricity_top_m', 'eccentricity_bottom_m', 'friction_force_n',
                     'moft_m'):
            assert getattr(a, name) == getattr(b, name), (phi, name)
        np.testing.assert_array_equal(a.hydrodynamic_pressure_pa, b.hydrodynamic_pressure_pa)
    summary = resumed.pop_cycle_summary()    # the 41 steps before the gap: a partial cycle
    assert summary.cycle == 0 and a.cycle == 1 and b.cycle == 0
    assert resumed.pop_cycle_summary() is None


def test_many_gaps_never_run_away():
    # Bursts of 100-700 lost deg (80 gaps in 100 cycles) at 1000 rpm, on the default
    # 30 x 8 grid: restarting from the piston's state before each gap ran away at the
    # 60th gap (step 5922: 1957 of 7894 steps not converged, eccentricity 8e98 m).
    import random
    rng = random.Random(1)
    config = SimConfig.from_flat({'grid.n_axial': 30, 'grid.n_circumferential': 8})
    pressure = CylinderPressureModel(config.engine, config.pressure_model)
    stepper = CrankStepper()
    worker, out = make_worker(config)
    d = 0
    while d < 100 * 720:
        if rng.random() < 0.002:
            d += rng.randint(100, 700)
        t = T0_NS + round(d * NS_PER_DEG)
        for r in (stepper.add_pressure(t, float(pressure.pressure_pa(d % 720)))
                  + stepper.add_crank(t, float(d % 720), RPM)):
            worker.solve(r)
        d += 1
    assert worker.gaps_resumed == 80 and out['errors'] == []
    clearance = CONFIG.piston.radial_clearance_m
    for _, res in out['results']:
        assert res.converged, res.crank_angle_deg
        assert max(abs(res.eccentricity_top_m), abs(res.eccentricity_bottom_m)) < 2 * clearance


def test_the_worker_resumes_on_any_advance_but_one_step():
    worker, out = make_worker()
    for k in (0, 1, 2):
        worker.solve(request(k))
    assert worker.gaps_resumed == 0
    worker.solve(request(4))                   # 10 deg: a step was lost
    assert worker.gaps_resumed == 1
    worker.solve(request(5 + 3 * 144))         # cycles skipped by the queue: one step on
    assert worker.gaps_resumed == 1
    worker.solve(request(6 + 3 * 144, after_gap=True))   # a time gap with 5 deg between
    assert worker.gaps_resumed == 2
    assert out['errors'] == [] and len(out['results']) == 6


@pytest.mark.parametrize('source, stale', [('measured', False), ('last_good', True)])
def test_a_step_on_the_last_good_pressure_is_flagged(source, stale):
    worker, out = make_worker()
    worker.solve(request(0, pressure_source=source))
    (_, result), = out['results']
    assert result.pressure_stale is stale
    assert worker.steps_pressure_stale == int(stale)


class FilmRecorder(Sink):
    """Keeps (crank angle, film) of every step handed on."""

    def __init__(self):
        self.films = []

    def on_step(self, result, stamp_ns=None, film=True):
        self.films.append((result.crank_angle_deg, film))


def test_films_follow_the_steps_sent_and_a_lost_step_does_not_shift_them():
    # The worker plans each step's film as it sends the step (SinkList.plan_film), so a
    # solver process returns only those films: every 4th step sent, step 5 lost on the way.
    recorder, errors = FilmRecorder(), []
    sinks = SinkList([recorder], film_every_n_steps=4)
    worker = SolverWorker(InlineSolver(Simulation(CONFIG)), StepQueue(10, 144), sinks,
                          errors.append)
    for k in range(20):
        worker.solve(request(k, pressure_pa=float('nan') if k == 5 else 1e5))
    assert len(errors) == 1 and 'step at 25 deg' in errors[0]
    assert recorder.films == [(5.0 * k, k % 4 == 0) for k in range(20) if k != 5]
    assert sinks.steps == 20
