"""The load basis (elastic.load_modes): trained once per case, cached, exact on its loads."""

import numpy as np
import pytest

from skirt_ros.core.config import ConfigError, SimConfig
from skirt_ros.core.elastic.load_basis import cycle_loads_n, LOAD_BASIS_PREFIX
from skirt_ros.core.elastic.operators import LowRankCompliance
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

# A coarse case, so that the training run to periodic takes seconds.
FLAT = {'grid.n_axial': 10, 'grid.n_circumferential': 4, 'solver.step_deg': 10.0,
        'solver.firing_window_deg': []}


def test_load_basis_is_trained_cached_and_bounded_on_the_cycle_it_carries(tmp_path):
    cfg = SimConfig.from_flat({**FLAT, 'elastic.load_modes': 6,
                               'elastic.cache_dir': str(tmp_path)})
    sim = Simulation.from_config(cfg)
    op = sim.compliance
    assert isinstance(op, LowRankCompliance)
    assert op.rank == 6
    assert len(list(tmp_path.glob(f'{LOAD_BASIS_PREFIX}_*.npz'))) == 1
    # A second construction reads the cache: the very same basis.
    again = Simulation.from_config(cfg).compliance
    np.testing.assert_array_equal(again.eigenvectors, op.eigenvectors)
    np.testing.assert_array_equal(again.eigenvalues_m_per_n, op.eigenvalues_m_per_n)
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
    with pytest.raises(ConfigError, match=r'elastic.load_modes = 145: must be in \[0, 144\]'):
        SimConfig.from_flat({'elastic.load_modes': 145})
    assert SimConfig.from_flat({'elastic.load_modes': 144}).elastic.load_modes == 144
    # two training speeds: two cycles of samples
    two = {'elastic.load_basis_speeds_rpm': [1000.0, 3000.0]}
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
    base = {**FLAT, 'elastic.load_modes': 6, 'elastic.cache_dir': str(tmp_path)}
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
    assert describe_skirt(SimConfig.from_flat({})) == (
        'elastic skirt, the eigenmodes of its compliance within elastic.modal_error 0.01 '
        '(2-norm bound)')
    assert describe_skirt(SimConfig.from_flat({'elastic.load_modes': 10})) == \
        'elastic skirt, 10 load modes trained at 1000 rpm'
    pooled = {'elastic.load_modes': 10, 'elastic.load_basis_speeds_rpm': [1000, 3000, 6000]}
    assert describe_skirt(SimConfig.from_flat(pooled)) == \
        'elastic skirt, 10 load modes trained at 1000, 3000, 6000 rpm'
