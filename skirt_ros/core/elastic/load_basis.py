"""
The load basis of the elastic coupling (elastic.load_modes > 0): POD modes of real loads.

The step's cost grows with the number of elastic unknowns. Instead of the
leading eigenmodes of C, this basis keeps the force patterns the skirt really
carries: the configured case is run to periodic once with the eigenmodes of
elastic.modal_error, and LowRankCompliance.from_loads takes the leading
C-weighted POD modes of the nodal loads of its last cycle. The result is
cached beside the compliance matrices, keyed by the compliance and the whole
configuration, so the training run is paid once per case. docs/ELASTIC.md
gives its accuracy against the dense compliance.
"""

import dataclasses
import json

import numpy as np

from skirt_ros.core.elastic import cache
from skirt_ros.core.elastic.operators import LowRankCompliance

LOAD_BASIS_PREFIX = 'load_basis'


def describe_skirt(config):
    """Say in one line which skirt model (and which elastic basis) config steps, for logs."""
    el = config.elastic
    if not el.enabled:
        return 'rigid skirt'
    if el.load_modes <= 0:
        return (f'elastic skirt, the eigenmodes of its compliance within elastic.modal_error '
                f'{el.modal_error:g} (2-norm bound)')
    speeds = el.load_basis_speeds_rpm or (config.engine.speed_rpm,)
    return (f'elastic skirt, {el.load_modes} load modes trained at '
            f'{", ".join(f"{v:g}" for v in speeds)} rpm')


def cycle_loads_n(steps, node_area_m2):
    """Nodal loads (steps, nodes) in N of the film plus contact pressure of each step."""
    return np.array([((s.hydrodynamic_pressure_pa + s.contact_pressure_pa)
                      * node_area_m2).ravel() for s in steps])


def training_loads_n(config, compliance, simulation_class):
    """
    Run the case to periodic with the eigenmodes; return the loads of its last cycle.

    With elastic.load_basis_speeds_rpm, one run per speed (the rest of the case as
    configured), their last cycles' loads stacked: a basis for a live engine whose
    speed moves over that range.
    """
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.runner import run_cycles
    speeds = config.elastic.load_basis_speeds_rpm or (config.engine.speed_rpm,)
    loads = []
    for speed_rpm in speeds:
        case = dataclasses.replace(config, engine=dataclasses.replace(
            config.engine, speed_rpm=float(speed_rpm)))
        sim = simulation_class(case)
        sim.compliance = compliance
        run = run_cycles(case, CylinderPressureModel(case.engine, case.pressure_model),
                         until_periodic=True, simulation=sim)
        if not run.converged:
            raise ValueError(f'elastic.load_modes = {config.elastic.load_modes}: the training '
                             f'run at {speed_rpm:g} rpm with the eigenmodes did not become '
                             f'periodic ({run.failure_reason or "solver.max_cycles reached"})')
        loads.append(cycle_loads_n(run.last_cycle, sim.grid.node_area_m2))
    return np.vstack(loads)


def load_basis(config, compliance, simulation_class):
    """Return the LowRankCompliance of elastic.load_modes load modes (cached)."""
    dense = compliance.matrix
    n_modes = int(config.elastic.load_modes)
    flat = config.to_flat()
    flat.pop('elastic.cache_dir')
    key = cache.cache_key({'compliance_sha256': cache._checksum(dense),
                           'config': json.dumps(flat, sort_keys=True, default=str)})
    path = cache.cache_path(config.elastic.cache_dir or cache.default_cache_dir(), key,
                            prefix=LOAD_BASIS_PREFIX)
    stored, _ = cache.load_cached(path, key, (dense.shape[0] + 1, n_modes))
    if stored is not None:
        op = LowRankCompliance(stored[0], stored[1:], 1.0,
                               description=f'{n_modes} load modes (cached)')
        return op
    loads = training_loads_n(config, compliance, simulation_class)
    op = LowRankCompliance.from_loads(dense, loads, rank=n_modes)
    cache.store(path, key, np.vstack([op.eigenvalues_m_per_n[None, :], op.eigenvectors]))
    return op
