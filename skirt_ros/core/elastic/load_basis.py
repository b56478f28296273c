"""
The load basis of the elastic coupling (elastic.load_modes > 0): POD modes of real loads.

The step's cost grows with the number of elastic unknowns. Instead of the
leading eigenmodes of C, this basis keeps the force patterns the skirt really
carries: training cases are run to periodic with the eigenmodes of
elastic.modal_error, and LowRankCompliance.from_loads takes the leading
C-weighted POD modes of the nodal loads of their last cycles. The training case is
the design as configured under the reference operating conditions (the
defaults' oil, liner temperatures, cylinder pressure and C_f) at the speeds of
elastic.load_basis_speeds_rpm, plus the paper's other oils at its speed, so that
one basis serves every oil, speed and load of one design; elastic.load_basis_case
= configured trains on the configured case itself. The result is cached beside
the compliance matrices, keyed by the compliance and the training case; so are the
training loads, keyed without elastic.load_modes, so that another number of modes
(or a number refused as more than the loads carry) costs no second training.
docs/ELASTIC.md gives its accuracy against the dense compliance.
"""

import dataclasses
import fcntl
import json

import numpy as np

from skirt_ros.core.elastic import cache
from skirt_ros.core.elastic.operators import LowRankCompliance, TooFewLoadPatterns

LOAD_BASIS_PREFIX = 'load_basis'
# Beside each basis: its largest deformation error on its own training loads.
TRAINING_ERROR_PREFIX = 'training_error'
# The nodal loads of the training cycles, whatever the number of modes taken from them.
TRAINING_LOADS_PREFIX = 'training_loads'

# The operating conditions of a bench run: what the reference case takes from the
# defaults. Every other key (geometry, surfaces, models, grid, solver, elastic) is
# the design, which the basis is trained on and keyed by.
OPERATING_KEYS = ('engine.speed_rpm', 'engine.crankcase_pressure_pa')
OPERATING_PREFIXES = ('oil.', 'thermal.', 'pressure_model.',
                      'contact.boundary_friction_coefficient')


class TrainingFailed(ValueError):
    """The training run of a load basis failed: the design steps with the eigenmodes."""


def describe_skirt(config, basis_failure=''):
    """
    Say in one line which skirt model (and which elastic basis) config steps, for logs.

    basis_failure: why the load basis could not be trained (Simulation.basis_failure).
    """
    el = config.elastic
    if not el.enabled:
        return 'rigid skirt'
    if el.load_modes <= 0 or basis_failure:
        return (f'elastic skirt, the eigenmodes of its compliance within elastic.modal_error '
                f'{el.modal_error:g} (2-norm bound)'
                + (', not the load basis: its training run failed' if basis_failure else ''))
    where = ('the reference case' if el.load_basis_case == 'reference'
             else 'the configured case')
    points = ', '.join(f'{c.oil.name} at {c.engine.speed_rpm:g} rpm'
                       for c in training_cases(config))
    return f'elastic skirt, {el.load_modes} load modes trained on {where}: {points}'


def _is_operating(key):
    return key in OPERATING_KEYS or key.startswith(OPERATING_PREFIXES)


def training_config(config):
    """
    Return the SimConfig the basis of config is trained on.

    elastic.load_basis_case = reference: config's design under the defaults'
    operating conditions (OPERATING_KEYS, OPERATING_PREFIXES); configured: config.
    """
    if config.elastic.load_basis_case == 'configured':
        return config
    from skirt_ros.core.config import DEFAULTS, SimConfig
    flat = {key: (DEFAULTS[key] if _is_operating(key) else value)
            for key, value in config.to_flat().items()}
    return SimConfig.from_flat(flat)


def cycle_loads_n(steps, node_area_m2):
    """Nodal loads (steps, nodes) in N of the film plus contact pressure of each step."""
    return np.array([((s.hydrodynamic_pressure_pa + s.contact_pressure_pa)
                      * node_area_m2).ravel() for s in steps])


def training_cases(config):
    """
    Return the cases (SimConfigs) whose periodic cycles train the basis of config.

    The training case (training_config) at each speed of elastic.load_basis_speeds_rpm
    ([] = its own speed): a basis for a live engine whose speed moves over that range.
    The reference case adds the paper's other oils (REFERENCE_OILS) at its own speed:
    a thinner oil loads the skirt in other patterns (more contact near firing).
    """
    from skirt_ros.core.config import REFERENCE_OILS
    training = training_config(config)
    speeds = config.elastic.load_basis_speeds_rpm or (training.engine.speed_rpm,)
    cases = [dataclasses.replace(training, engine=dataclasses.replace(
        training.engine, speed_rpm=float(v))) for v in speeds]
    if config.elastic.load_basis_case == 'reference':
        cases += [training.updated({'oil.name': name}) for name in REFERENCE_OILS
                  if name != training.oil.name]
    return cases


def training_loads_n(config, compliance, simulation_class):
    """
    Run each training case to periodic with the eigenmodes; stack their last cycles' loads.

    A valid last cycle is used even if solver.max_cycles came before periodicity.
    """
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.runner import run_cycles
    loads = []
    for case in training_cases(config):
        sim = simulation_class(case)
        sim.compliance = compliance
        run = run_cycles(case, CylinderPressureModel(case.engine, case.pressure_model),
                         until_periodic=True, simulation=sim)
        # A valid last cycle is a fair sample of the design's loads, periodic or not
        # (a coarse grid may settle on a cycle-to-cycle oscillation); a failed one is not.
        if run.failure_reason or len(run.last_cycle) != case.solver.steps_per_cycle:
            raise TrainingFailed(
                f'elastic.load_modes = {config.elastic.load_modes}: the training run '
                f'({config.elastic.load_basis_case} case, {case.oil.name} at '
                f'{case.engine.speed_rpm:g} rpm) with the eigenmodes failed '
                f'({run.failure_reason or "its last cycle stopped early"})')
        loads.append(cycle_loads_n(run.last_cycle, sim.grid.node_area_m2))
    return np.vstack(loads)


def load_basis(config, compliance, simulation_class):
    """
    Return the LowRankCompliance of elastic.load_modes load modes (cached).

    A miss trains under an exclusive lock on the cache entry, so that processes
    building the same design at once (a study's workers, the node and a test)
    train it once and the others read it. Raises TrainingFailed if the training
    run fails (nothing is cached then).
    """
    dense = compliance.matrix
    n_modes = int(config.elastic.load_modes)
    training = training_config(config)
    flat = training.to_flat()
    flat.pop('elastic.cache_dir')
    cases = training_cases(config)
    points = [[c.oil.name, c.engine.speed_rpm] for c in cases]
    what = {'compliance_sha256': cache._checksum(dense),
            'training_case': json.dumps(flat, sort_keys=True, default=str),
            'training_points': json.dumps(points)}
    key = cache.cache_key(what)
    path = cache.cache_path(config.elastic.cache_dir or cache.default_cache_dir(), key,
                            prefix=LOAD_BASIS_PREFIX)
    shape = (dense.shape[0] + 1, n_modes)
    error_path = cache.cache_path(path.parent, key, prefix=TRAINING_ERROR_PREFIX)
    stored, _ = cache.load_cached(path, key, shape)
    if stored is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path.with_suffix('.lock'), 'a') as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            stored, _ = cache.load_cached(path, key, shape)   # trained while we waited?
            if stored is None:
                loads = _training_loads(config, compliance, simulation_class, what, cases,
                                        path.parent)
                op = _from_training_loads(dense, loads, n_modes)
                errors = np.array([training_error_m(dense, loads, op)])
                cache.store(error_path, key, errors)
                cache.store(path, key, np.vstack([op.eigenvalues_m_per_n[None, :],
                                                  op.eigenvectors]))
                op.training_error_m, op.training_deformation_m = errors[0]
                return op
    op = LowRankCompliance(stored[0], stored[1:], 1.0,
                           description=f'{n_modes} load modes (cached)')
    errors, _ = cache.load_cached(error_path, key, (1, 2))
    if errors is not None:
        op.training_error_m, op.training_deformation_m = errors[0]
    return op


def _training_loads(config, compliance, simulation_class, what, cases, cache_dir):
    """
    Return training_loads_n of config, from the cache if there (keyed without load_modes).

    Called under the basis's lock; the loads are stored before any basis is made from
    them, so a number of modes refused as too many still leaves them for the next try.
    """
    flat = json.loads(what['training_case'])
    flat.pop('elastic.load_modes')
    key = cache.cache_key({**what, 'training_case': json.dumps(flat, sort_keys=True)})
    path = cache.cache_path(cache_dir, key, prefix=TRAINING_LOADS_PREFIX)
    n_nodes = compliance.matrix.shape[0]
    shape = (sum(c.solver.steps_per_cycle for c in cases), n_nodes)
    loads, _ = cache.load_cached(path, key, shape)
    if loads is None:
        loads = training_loads_n(config, compliance, simulation_class)
        cache.store(path, key, loads)
    return loads


def _from_training_loads(dense, loads_n, n_modes):
    """LowRankCompliance.from_loads, with too many modes refused as elastic.load_modes."""
    from skirt_ros.core.config import ConfigError
    try:
        return LowRankCompliance.from_loads(dense, loads_n, rank=n_modes)
    except TooFewLoadPatterns as err:
        raise ConfigError(
            f'elastic.load_modes = {n_modes}: must be in [0, {err.independent}] for this '
            f'design, the independent load patterns of its training cycles') from None


def training_error_m(dense, loads_n, op):
    """
    Return (largest |C F - C_W F|, largest |C F|) over the training loads F, in m.

    The basis's stated error on the loads it was made from: the node logs it, and
    docs/ELASTIC.md measures it on cases it was not trained on.
    """
    exact = loads_n @ dense                  # rows: C F (C is symmetric)
    modal = (loads_n @ op.eigenvectors) * op.eigenvalues_m_per_n
    error = np.linalg.norm(exact - modal @ op.eigenvectors.T, axis=1)
    return float(error.max()), float(np.linalg.norm(exact, axis=1).max())
