"""The solver in its own process steps exactly as in the node's thread, and survives a kill."""

import os
import signal

import numpy as np
import pytest

from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.results import FIELD_ARRAY_NAMES, pack_step_result, StepResult
from skirt_ros.core.results import unpack_step_result
from skirt_ros.core.simulation import Simulation
from skirt_ros.solver_process import build_simulation, InlineSolver, ProcessSolver
from skirt_ros.stepping import StepRequest

CONFIG = SimConfig.from_flat({'grid.n_axial': 10, 'grid.n_circumferential': 6,
                              'elastic.enabled': False})
RPM = 1000.0
NS_PER_STEP = round(5.0 * 1e9 / (6.0 * RPM))


def requests(first, count, after_gap_at=()):
    """Return steps first.. of a firing engine at 1000 rpm; a gap flagged at after_gap_at."""
    pressure = CylinderPressureModel(CONFIG.engine, CONFIG.pressure_model)
    return [StepRequest(k, 5.0 * (k % 144), 10**9 + k * NS_PER_STEP, RPM,
                        float(pressure.pressure_pa(5.0 * (k % 144))),
                        after_gap=k in after_gap_at)
            for k in range(first, first + count)]


def same_result(a, b):
    """Assert every field of two StepResults or CycleSummaries equal (NaN = NaN; times aside)."""
    for name in type(a).__dataclass_fields__:
        if name == 'solver_time_s':
            continue
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, str):
            assert x == y, name
        else:
            assert np.array_equal(x, y, equal_nan=True), name
    return True


def test_a_packed_step_result_unpacks_to_the_same_result():
    # A real step, every array of its own shape and values, and the empty default.
    real = Simulation.from_config(CONFIG).step(0.0, 1e5, RPM)
    rng = np.random.default_rng(7)
    odd = StepResult(cycle=3, crank_angle_deg=12.5, failure_reason='why', converged=False,
                     pressure_stale=True, axial_position_m=rng.random(4),
                     theta_rad=rng.random(3),
                     **{n: rng.random((k + 1, k + 2)) for k, n in enumerate(FIELD_ARRAY_NAMES)})
    for result in (real, odd, StepResult()):
        packed = pack_step_result(result)
        assert packed[2].dtype == np.float64 and packed[2].ndim == 1    # one buffer
        back = unpack_step_result(packed)
        assert same_result(result, back) and back.solver_time_s == result.solver_time_s
        assert [type(getattr(back, n)) for n in back.__dataclass_fields__] == [
            type(getattr(result, n)) for n in result.__dataclass_fields__]


def without_film(result):
    """Return a copy of a StepResult with its film fields and grid coordinates left out."""
    return unpack_step_result(pack_step_result(result, with_film=False))


def test_a_step_without_its_film_keeps_its_scalars_and_deformation_only():
    # Steps whose film no sink sends cross the pipe without it (issue 15, item 3).
    result = Simulation.from_config(CONFIG).step(0.0, 1e5, RPM)
    result.elastic_deformation_m = np.arange(result.film_thickness_m.size,
                                             dtype=float).reshape(result.film_thickness_m.shape)
    full, bare = pack_step_result(result), pack_step_result(result, with_film=False)
    assert bare[2].size == result.elastic_deformation_m.size     # the deformation alone
    assert full[2].size == sum(getattr(result, n).size for n in FIELD_ARRAY_NAMES) + \
        result.axial_position_m.size + result.theta_rad.size
    back = without_film(result)
    assert np.array_equal(back.elastic_deformation_m, result.elastic_deformation_m)
    left_out = [n for n in FIELD_ARRAY_NAMES + ('axial_position_m', 'theta_rad')
                if n != 'elastic_deformation_m']
    empty = StepResult()
    for name in left_out:
        assert np.array_equal(getattr(back, name), getattr(empty, name)), name
        setattr(back, name, getattr(result, name))     # the rest is the step itself
    assert same_result(result, back)


@pytest.fixture(scope='module')
def process_solver():
    solver = ProcessSolver(CONFIG)
    yield solver
    solver.close()


def test_the_process_steps_bit_for_bit_as_the_thread_does(process_solver):
    # Two batches in flight at once, a gap, and a setting between batches: the same
    # outcomes as the Simulation stepped in this process.
    inline = InlineSolver(Simulation.from_config(CONFIG))
    batches = [requests(0, 100), requests(100, 60, after_gap_at=(130,)), requests(160, 150)]
    outcomes = {}
    for name, solver in (('inline', inline), ('process', process_solver)):
        solver.submit(batches[0])
        solver.submit(batches[1])
        got = solver.collect() + solver.collect()
        solver.apply('boundary_friction_coefficient', 0.05)
        solver.submit(batches[2])
        assert solver.ready(60.0)
        outcomes[name] = got + solver.collect()
    inline_out, process_out = outcomes['inline'], outcomes['process']
    assert len(process_out) == sum(map(len, batches)) == 310
    assert [o.gap_resumed for o in process_out] == [o.gap_resumed for o in inline_out]
    assert sum(o.gap_resumed for o in process_out) == 1            # the flagged gap at 130
    assert all(o.error == '' for o in process_out)
    assert all(same_result(a.result, b.result) for a, b in zip(inline_out, process_out))
    summaries = [(a.summary, b.summary) for a, b in zip(inline_out, process_out)
                 if a.summary is not None or b.summary is not None]
    assert len(summaries) >= 1                                     # a cycle closed at 143
    assert all(same_result(a, b) for a, b in summaries)


def test_the_process_sends_the_film_of_the_steps_asked_for_only():
    # The node asks for every 3rd film: those outcomes equal the thread's; the others
    # are the thread's without their film fields (and empty coordinates).
    batch = requests(0, 30)
    films = [k % 3 == 0 for k in range(30)]
    inline = InlineSolver(Simulation.from_config(CONFIG))
    inline.submit(batch, films)
    fresh = ProcessSolver(CONFIG)
    try:
        fresh.submit(batch, films)
        got = fresh.collect()
    finally:
        fresh.close()
    for film, a, b in zip(films, inline.collect(), got):
        assert same_result(a.result if film else without_film(a.result), b.result)
        assert (b.result.film_thickness_m.size > 0) == film


def test_a_killed_process_is_replaced_and_only_its_batch_is_lost(process_solver):
    process_solver.submit(requests(0, 5))
    assert len(process_solver.collect()) == 5
    os.kill(process_solver._process.pid, signal.SIGKILL)
    process_solver._process.join(10.0)
    lost = requests(5, 3)
    process_solver.submit(lost)
    outcomes = process_solver.collect()
    assert [o.result for o in outcomes] == [None] * 3
    assert all('the solver process ended' in o.error for o in outcomes)
    assert process_solver.restarts == 1
    # The new process starts afresh: its first step equals a new Simulation's first step.
    process_solver.submit(requests(8, 2))
    fresh = InlineSolver(Simulation.from_config(CONFIG))
    fresh.apply('boundary_friction_coefficient', 0.05)   # re-applied after the restart
    fresh.submit(requests(8, 2))
    assert all(same_result(a.result, b.result)
               for a, b in zip(process_solver.collect(), fresh.collect()))


def test_the_process_reports_the_skirt_model_it_steps_and_a_failed_basis(tmp_path, capsys):
    # One coupled iteration with tolerances no step meets: the load basis cannot be
    # trained, so the process steps with the eigenmodes and must say so to the node.
    cfg = SimConfig.from_flat({
        'grid.n_axial': 10, 'grid.n_circumferential': 4, 'solver.step_deg': 10.0,
        'solver.firing_window_deg': [], 'elastic.load_basis_speeds_rpm': [],
        'elastic.load_modes': 6, 'elastic.cache_dir': str(tmp_path),
        'solver.max_iterations': 1, 'solver.eccentricity_tolerance': 1e-12,
        'solver.pressure_tolerance': 1e-12})
    inline, lines = build_simulation(cfg)
    assert inline.basis_failure
    # The build's warning is kept for the node to log once, not printed on stderr too.
    assert lines == [f'{inline.basis_failure}; stepping with the eigenmodes instead']
    assert capsys.readouterr().err == ''
    solver = ProcessSolver(cfg)
    try:
        assert solver.basis_failure == inline.basis_failure
        assert solver.model_warnings == lines
        assert solver.skirt_description == inline.skirt_description
        assert 'not the load basis' in solver.skirt_description
        assert solver.model_build_s > 0.0
    finally:
        solver.close()


def test_the_process_reports_a_load_basis_that_misses_much_of_its_training_deformation(
        tmp_path):
    # Three load modes on the coarse grid miss 44 % of the clearance on their own loads.
    cfg = SimConfig.from_flat({
        'grid.n_axial': 10, 'grid.n_circumferential': 4, 'solver.step_deg': 10.0,
        'solver.firing_window_deg': [], 'elastic.load_basis_speeds_rpm': [],
        'elastic.load_modes': 3, 'elastic.cache_dir': str(tmp_path)})
    inline, lines = build_simulation(cfg)
    share = inline.compliance.training_error_m / cfg.piston.radial_clearance_m
    assert share > 0.1
    assert (f'misses up to {1e6 * inline.compliance.training_error_m:.2f} um of the '
            f'deformation of its own training loads, {100 * share:.0f} % of the radial '
            'clearance') in inline.basis_warning
    assert lines == [inline.basis_warning]      # logged once, for the node to report
    solver = ProcessSolver(cfg)
    try:
        assert solver.model_warnings == lines
    finally:
        solver.close()
    # Six modes miss 9 % of it: no warning.
    six = Simulation.from_config(cfg.updated({'elastic.load_modes': 6}))
    assert six.compliance.training_error_m < 0.1 * cfg.piston.radial_clearance_m
    assert six.basis_warning == ''


def test_the_process_runs_on_the_cpu_it_is_given():
    # The process pins itself (cpu_affinity.pin_process) and still steps as the thread does.
    cpu = max(os.sched_getaffinity(0))
    solver = ProcessSolver(CONFIG, cpu=cpu)
    try:
        assert os.sched_getaffinity(solver._process.pid) == {cpu}
        solver.submit(requests(0, 20))
        outcomes = solver.collect()
    finally:
        solver.close()
    inline = InlineSolver(Simulation.from_config(CONFIG))
    inline.submit(requests(0, 20))
    for a, b in zip(outcomes, inline.collect()):
        assert same_result(a.result, b.result)
