"""The load basis (elastic.load_modes): trained once per design, cached, exact on its loads."""

import numpy as np
import pytest

from skirt_ros.core.config import ConfigError, SimConfig
from skirt_ros.core.elastic.load_basis import cycle_loads_n, LOAD_BASIS_PREFIX, training_config
from skirt_ros.core.elastic.load_basis import training_loads_n
from skirt_ros.core.elastic.operators import LowRankCompliance
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

# A coarse case, so that the training run to periodic takes seconds (one speed).
FLAT = {'grid.n_axial': 10, 'grid.n_circumferential': 4, 'solver.step_deg': 10.0,
        'solver.firing_window_deg': [], 'elastic.load_basis_speeds_rpm': []}


def test_load_basis_is_trained_cached_and_bounded_on_the_cycle_it_carries(tmp_path):
    cfg = SimConfig.from_flat({**FLAT, 'elastic.load_modes': 6,
                               'elastic.cache_dir': str(tmp_path)})
    sim = Simulation.from_config(cfg)
    op = sim.compliance
    assert isinstance(op, LowRankCompliance)
    assert op.rank == 6
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 1
    # A second construction reads the cache: the very same basis, and its stated error.
    again = Simulation.from_config(cfg)
    np.testing.assert_array_equal(again.compliance.eigenvectors, op.eigenvectors)
    np.testing.assert_array_equal(again.compliance.eigenvalues_m_per_n, op.eigenvalues_m_per_n)
    assert (again.compliance.training_error_m, again.compliance.training_deformation_m) == \
        (op.training_error_m, op.training_deformation_m)
    # That error is the largest |C F - C_W F| over the training loads, run again here.
    eigen = Simulation.from_config(cfg.updated({'elastic.load_modes': 0}))
    loads = training_loads_n(cfg, eigen.compliance, Simulation)
    exact = loads @ eigen.compliance.matrix
    errors = np.linalg.norm(exact - np.array([op.deformation_m(f) for f in loads]), axis=1)
    assert op.training_error_m == pytest.approx(errors.max(), rel=1e-9)
    assert op.training_deformation_m == pytest.approx(np.linalg.norm(exact, axis=1).max(),
                                                      rel=1e-12)
    assert 0.0 < op.training_error_m < op.training_deformation_m
    assert f'on its training loads |C F - C_W F| <= {1e6 * op.training_error_m:.2f} um' in \
        again.skirt_description
    # The case runs to periodic on the basis, and on each of its own loads the
    # deformation error against the dense C stays within the per-load bound.
    dense = Simulation.from_config(cfg.updated({'elastic.load_modes': 0})).compliance.matrix
    run = run_cycles(cfg, CylinderPressureModel(cfg.engine, cfg.pressure_model),
                     until_periodic=True, simulation=sim)
    assert run.converged
    loads = cycle_loads_n(run.last_cycle, sim.grid.node_area_m2)
    assert np.abs(loads).max() > 0.0
    for f in loads:
        error = np.linalg.norm(dense @ f - op.deformation_m(f))
        assert error <= op.error_bound_m(dense, f) * (1 + 1e-9) + 1e-18


def test_more_load_modes_than_steps_in_the_training_cycle_are_refused():
    one = {'elastic.load_basis_speeds_rpm': [], 'elastic.load_basis_case': 'configured'}
    with pytest.raises(ConfigError, match=r'elastic.load_modes = 145: must be in \[0, 144\]'):
        SimConfig.from_flat({**one, 'elastic.load_modes': 145})
    assert SimConfig.from_flat({**one, 'elastic.load_modes': 144}).elastic.load_modes == 144
    # the defaults train on three speeds and two more oils: five cycles of samples
    assert SimConfig.from_flat({'elastic.load_modes': 720}).elastic.load_modes == 720
    with pytest.raises(ConfigError, match=r'elastic.load_modes = 721: must be in \[0, 720\]'):
        SimConfig.from_flat({'elastic.load_modes': 721})
    # two training speeds: two cycles of samples
    two = {'elastic.load_basis_speeds_rpm': [1000.0, 3000.0],
           'elastic.load_basis_case': 'configured'}
    assert SimConfig.from_flat({**two, 'elastic.load_modes': 288}).elastic.load_modes == 288
    with pytest.raises(ConfigError, match=r'elastic.load_modes = 289: must be in \[0, 288\]'):
        SimConfig.from_flat({**two, 'elastic.load_modes': 289})
    with pytest.raises(ConfigError, match=r'elastic.load_basis_speeds_rpm = \[1000.0, 0.0\]: '
                                          r'each value must be in \(0, 20000\] rpm'):
        SimConfig.from_flat({'elastic.load_basis_speeds_rpm': [1000.0, 0.0]})


def _loads_at(cfg, sim, speed_rpm):
    """Return the nodal loads of the last cycle of cfg run to periodic at speed_rpm on sim."""
    case = cfg.updated({'engine.speed_rpm': speed_rpm})
    sim.reset()
    run = run_cycles(case, CylinderPressureModel(case.engine, case.pressure_model),
                     until_periodic=True, simulation=sim)
    assert run.converged
    return cycle_loads_n(run.last_cycle, sim.grid.node_area_m2)


def test_a_basis_trained_over_speeds_carries_each_speed_better_than_one_trained_at_one(tmp_path):
    # A live engine's speed moves: the basis trained on 1000 and 4000 rpm together must
    # carry the 4000 rpm loads with less elastic energy dropped, F^T (C - C_W) F, than
    # the basis of 1000 rpm alone, and stay within the per-load bound at both speeds.
    # Trained on the configured case, so that the speeds alone differ (the reference
    # case adds two oils to both bases: 0.50x at 4000 rpm then).
    base = {**FLAT, 'elastic.load_modes': 6, 'elastic.cache_dir': str(tmp_path),
            'elastic.load_basis_case': 'configured'}
    one = Simulation.from_config(SimConfig.from_flat(base)).compliance
    cfg = SimConfig.from_flat({**base, 'elastic.load_basis_speeds_rpm': [1000.0, 4000.0]})
    sim = Simulation.from_config(cfg)
    pooled = sim.compliance
    assert pooled.rank == 6
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 2  # its own cache entry
    dense = Simulation.from_config(cfg.updated({'elastic.load_modes': 0})).compliance.matrix
    dropped = {}
    for speed in (1000.0, 4000.0):
        loads = _loads_at(cfg, sim, speed)
        for f in loads:
            error = np.linalg.norm(dense @ f - pooled.deformation_m(f))
            assert error <= pooled.error_bound_m(dense, f) * (1 + 1e-9) + 1e-18
        dropped[speed] = [sum(f @ (dense @ f - op.deformation_m(f)) for f in loads)
                          for op in (one, pooled)]
    # (measured: 0.38x at 4000 rpm, 2.3x at 1000 rpm, 0.53x over both speeds)
    assert dropped[4000.0][1] < 0.5 * dropped[4000.0][0], dropped
    assert sum(d[1] for d in dropped.values()) < sum(d[0] for d in dropped.values()), dropped


def test_the_node_log_names_the_skirt_model_and_its_basis():
    from skirt_ros.core.elastic.load_basis import describe_skirt
    assert describe_skirt(SimConfig.from_flat({'elastic.enabled': False})) == 'rigid skirt'
    assert describe_skirt(SimConfig.from_flat({'elastic.load_modes': 0})) == (
        'elastic skirt, the eigenmodes of its compliance within elastic.modal_error 0.01 '
        '(2-norm bound)')
    assert describe_skirt(SimConfig.from_flat({})) == (
        'elastic skirt, 16 load modes trained on the reference case: SAE-30 at 1000 rpm, '
        'SAE-30 at 3000 rpm, SAE-30 at 6000 rpm, SAE-20 at 1000 rpm, SAE-50 at 1000 rpm')
    own = {'elastic.load_modes': 10, 'elastic.load_basis_speeds_rpm': [],
           'elastic.load_basis_case': 'configured', 'engine.speed_rpm': 2500.0,
           'oil.name': 'SAE-50'}
    assert describe_skirt(SimConfig.from_flat(own)) == \
        'elastic skirt, 10 load modes trained on the configured case: SAE-50 at 2500 rpm'
    # the reference case runs at the defaults' speed and oils, whatever the configured ones
    assert describe_skirt(SimConfig.from_flat({**own, 'elastic.load_basis_case': 'reference'})) \
        == ('elastic skirt, 10 load modes trained on the reference case: SAE-30 at 1000 rpm, '
            'SAE-20 at 1000 rpm, SAE-50 at 1000 rpm')


# Operating conditions of a bench run, away from the defaults, and one design change.
OPERATING = {'oil.name': 'SAE-50', 'engine.speed_rpm': 4200.0,
             'pressure_model.heat_release_j': 700.0, 'thermal.liner_temperature_tdc_c': 150.0,
             'contact.boundary_friction_coefficient': 0.05}


def test_the_reference_case_keeps_the_design_and_takes_the_reference_operating_point():
    design = {'piston.profile.rise_m': 15e-6, 'grid.n_axial': 20, 'elastic.load_modes': 12}
    cfg = SimConfig.from_flat({**design, **OPERATING})
    reference = SimConfig.from_flat(design)
    assert training_config(cfg) == reference
    assert training_config(cfg).oil.name == 'SAE-30'
    configured = cfg.updated({'elastic.load_basis_case': 'configured'})
    assert training_config(configured) is configured


def test_one_basis_serves_every_operating_point_of_a_design_and_a_new_design_trains_its_own(
        tmp_path):
    base = {**FLAT, 'elastic.load_modes': 6, 'elastic.cache_dir': str(tmp_path)}
    first = Simulation.from_config(SimConfig.from_flat(base)).compliance
    other = Simulation.from_config(SimConfig.from_flat({**base, **OPERATING})).compliance
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 1
    np.testing.assert_array_equal(other.eigenvectors, first.eigenvectors)
    np.testing.assert_array_equal(other.eigenvalues_m_per_n, first.eigenvalues_m_per_n)
    # another profile is another design: its own training run and cache entry
    reprofiled = {**base, 'piston.profile.rise_m': 10e-6}
    new = Simulation.from_config(SimConfig.from_flat(reprofiled)).compliance
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 2
    assert np.abs(new.eigenvectors - first.eigenvectors).max() > 1e-3
    # trained on the configured case, the operating point is part of the key
    own = {**base, **OPERATING, 'elastic.load_basis_case': 'configured'}
    Simulation.from_config(SimConfig.from_flat(own))
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 3


def test_the_reference_basis_carries_an_operating_point_it_was_not_trained_on(tmp_path):
    # One basis per design is trained at the reference oil and load only. On another oil,
    # speed, load and liner temperature (loads of a run with the eigenmodes, neutral to
    # both bases) its deformation error against the dense C must be about that of a
    # basis trained on that very operating point, and well below as many eigenmodes'.
    base = {**FLAT, 'elastic.load_modes': 10, 'elastic.cache_dir': str(tmp_path),
            'elastic.load_basis_speeds_rpm': [1000.0, 4000.0]}
    cfg = SimConfig.from_flat({**base, **OPERATING})
    reference = Simulation.from_config(cfg).compliance
    own = Simulation.from_config(cfg.updated({'elastic.load_basis_case': 'configured'}))
    eigen = Simulation.from_config(cfg.updated({'elastic.load_modes': 0}))
    dense = eigen.compliance.matrix
    loads = _loads_at(cfg, eigen, OPERATING['engine.speed_rpm'])
    exact = loads @ dense.T

    errors = {name: np.linalg.norm(
        exact - np.array([op.deformation_m(f) for f in loads]), axis=1).max()
        for name, op in (('reference', reference), ('own', own.compliance),
                         ('eigen', LowRankCompliance.from_dense(dense, rank=10)))}
    assert np.linalg.norm(exact, axis=1).max() > 1e-6
    # (measured: 0.72, 0.83 and 2.69 um; the largest deformation is 68 um)
    assert errors['reference'] <= 1.25 * errors['own'], errors
    assert errors['reference'] <= 0.5 * errors['eigen'], errors
    for f in loads:
        error = np.linalg.norm(dense @ f - reference.deformation_m(f))
        assert error <= reference.error_bound_m(dense, f) * (1 + 1e-9) + 1e-18


def test_a_design_whose_training_fails_steps_with_the_eigenmodes_and_says_why(tmp_path):
    # One coupled iteration with tolerances no step meets: the training run fails.
    cfg = SimConfig.from_flat({**FLAT, 'elastic.load_modes': 6,
                               'elastic.cache_dir': str(tmp_path),
                               'solver.max_iterations': 1, 'solver.eccentricity_tolerance': 1e-12,
                               'solver.pressure_tolerance': 1e-12})
    sim = Simulation.from_config(cfg)
    assert 'the training run (reference case, SAE-30 at 1000 rpm) with the eigenmodes failed' in \
        sim.basis_failure
    assert sim.skirt_description == (
        'elastic skirt, the eigenmodes of its compliance within elastic.modal_error 0.01 '
        '(2-norm bound), not the load basis: its training run failed')
    eigen = Simulation.from_config(cfg.updated({'elastic.load_modes': 0}))
    np.testing.assert_array_equal(sim.compliance.matrix, eigen.compliance.matrix)
    assert sim._modes()[1].size == eigen._modes()[1].size
    assert not list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))   # nothing cached


def test_more_load_modes_than_the_training_loads_carry_are_refused_naming_the_most(
        tmp_path, capsys):
    from skirt_ros.cli.main import main
    base = {**FLAT, 'elastic.cache_dir': str(tmp_path)}
    eigen = Simulation.from_config(SimConfig.from_flat({**base, 'elastic.load_modes': 0}))
    loads = training_loads_n(SimConfig.from_flat({**base, 'elastic.load_modes': 1}),
                             eigen.compliance, Simulation)
    # Independent patterns counted here by an SVD of F C^1/2 (from_loads: eigh of F C F^T).
    lam, vec = np.linalg.eigh(eigen.compliance.matrix)
    s = np.linalg.svd(loads @ (vec * np.sqrt(np.clip(lam, 0.0, None))), compute_uv=False)
    independent = int(np.sum(s ** 2 > 1e-14 * s[0] ** 2))
    assert independent < loads.shape[0]       # so the config check alone cannot refuse it
    too_many = SimConfig.from_flat({**base, 'elastic.load_modes': independent + 1})
    with pytest.raises(ConfigError, match=rf'elastic.load_modes = {independent + 1}: must be '
                                          rf'in \[0, {independent}\] for this design'):
        Simulation.from_config(too_many)
    assert not list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))   # nothing cached
    most = Simulation.from_config(too_many.updated({'elastic.load_modes': independent}))
    assert most.compliance.rank == independent
    # The command line says it in one line, exit code 2, no traceback.
    args = [f'{key}={value}' for key, value in base.items() if key != 'solver.firing_window_deg']
    argv = ['sim', '--cycles', '1', '--set', 'solver.firing_window_deg=[]',
            '--set', f'elastic.load_modes={independent + 1}']
    for arg in args:
        argv += ['--set', arg]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip() == (f'skirt sim: elastic.load_modes = {independent + 1}: must be in '
                           f'[0, {independent}] for this design, the independent load '
                           'patterns of its training cycles')


def test_another_number_of_load_modes_reuses_the_training_loads(tmp_path, monkeypatch):
    """The training cycles are run once per design: any load_modes is cut from their loads."""
    from skirt_ros.core.elastic import load_basis
    runs = []
    real = load_basis.training_loads_n

    def counted(*args):
        runs.append(1)
        return real(*args)

    monkeypatch.setattr(load_basis, 'training_loads_n', counted)
    base = {**FLAT, 'elastic.cache_dir': str(tmp_path)}
    six = Simulation.from_config(SimConfig.from_flat({**base, 'elastic.load_modes': 6}))
    four = Simulation.from_config(SimConfig.from_flat({**base, 'elastic.load_modes': 4}))
    assert len(runs) == 1
    assert len(list(tmp_path.glob(f'{load_basis.TRAINING_LOADS_PREFIX}_*.npz'))) == 1
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 2
    # Cut from the stored loads, the 4 modes are those made from loads trained afresh.
    fresh_dir = tmp_path / 'fresh'
    fresh = Simulation.from_config(SimConfig.from_flat(
        {**base, 'elastic.load_modes': 4, 'elastic.cache_dir': str(fresh_dir)}))
    assert len(runs) == 2
    np.testing.assert_array_equal(four.compliance.eigenvectors, fresh.compliance.eigenvectors)
    np.testing.assert_array_equal(four.compliance.eigenvalues_m_per_n,
                                  fresh.compliance.eigenvalues_m_per_n)
    assert four.compliance.training_error_m == fresh.compliance.training_error_m
    assert six.compliance.rank == 6 and four.compliance.rank == 4
    # As many modes as training steps pass the config check but not the loads' patterns
    # (test_more_load_modes_than_the_training_loads_carry_are_refused_naming_the_most):
    # refused again at once, untrained.
    cfg = SimConfig.from_flat({**base, 'elastic.load_modes': 1})
    rows = sum(c.solver.steps_per_cycle for c in load_basis.training_cases(cfg))
    too_many = SimConfig.from_flat({**base, 'elastic.load_modes': rows})
    for _ in range(2):
        with pytest.raises(ConfigError, match=f'elastic.load_modes = {rows}: must be in'):
            Simulation.from_config(too_many)
    assert len(runs) == 2
