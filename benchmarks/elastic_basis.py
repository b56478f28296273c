"""
Elastic basis study: cycle figures, deformation error against the dense compliance, cost.

Runs the default case (elastic skirt) to periodic with each basis given and
compares it with the reference, the eigenmodes of the dense compliance within
elastic.modal_error. A basis is `eigen:R` (the R leading
eigenpairs of C) or `loads:R` (the Galerkin compliance of the R leading
C-weighted POD modes of the reference's cycle loads, LowRankCompliance.from_loads).
For every step of each run's last cycle it measures the deformation error of
the basis against the dense C on that step's own load F: |C F - C_r F|, also
relative to |C F|. Costs are CPU seconds (time.process_time) per step, which a
shared machine's load distorts less than wall time; the load is printed.
Usage: python benchmarks/elastic_basis.py [--basis eigen:8 loads:6 ...] [--set key=value]
       [--train-set key=value] [--train-speeds 1000 3000 6000]
"""

import argparse
import json
import os
import shlex
import sys
import time

import numpy as np
from skirt_ros.core.elastic.load_basis import cycle_loads_n
from skirt_ros.core.elastic.operators import LowRankCompliance
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from threadpoolctl import threadpool_limits

FIGURES = ('fmep_pa', 'mean_power_loss_w', 'friction_work_j', 'min_moft_m',
           'max_hydrodynamic_pressure_pa', 'max_contact_pressure_pa')


def _run(config, compliance, dense):
    """Run to periodic with a compliance; return figures, errors, cost and the loads."""
    sim = Simulation.from_config(config)
    sim.compliance = compliance
    counts0 = sim.solver_counts.copy()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    run = run_cycles(config, CylinderPressureModel(config.engine, config.pressure_model),
                     until_periodic=True, simulation=sim)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    n_steps = len(run.cycles) * config.solver.steps_per_cycle
    forces = cycle_loads_n(run.last_cycle, sim.grid.node_area_m2)
    exact = forces @ dense.T
    approx = np.array([compliance.deformation_m(f) for f in forces])
    err = np.linalg.norm(exact - approx, axis=1)
    size = np.linalg.norm(exact, axis=1)
    last = run.cycles[-1]
    work = sim.solver_counts - counts0
    return {
        'converged': run.converged, 'cycles': len(run.cycles),
        'modes': int(sim._modes()[1].size),
        'cpu_ms_per_step': 1e3 * cpu / n_steps, 'wall_ms_per_step': 1e3 * wall / n_steps,
        'land_solves_per_step': float(work[1]) / n_steps,
        'factorizations_per_step': float(work[0]) / n_steps,
        'figures': {k: float(getattr(last, k)) for k in FIGURES},
        'deformation_error_max_m': float(err.max()),
        'deformation_error_rel_max': float(np.max(err / np.maximum(size, 1e-300))),
        'deformation_error_rel_to_largest': float(err.max() / size.max()),
        'deformation_max_m': float(np.abs(exact).max()),
    }, forces


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--basis', nargs='+', default=['eigen:12', 'eigen:8', 'loads:8'])
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--train-set', action='append', default=[], metavar='KEY=VALUE',
                        help='overrides of the run whose loads train the loads basis '
                        '(default: the same case)')
    parser.add_argument('--train-speeds', nargs='+', type=float, default=[], metavar='RPM',
                        help='train the loads basis on the cycles at these speeds together '
                        '(as elastic.load_basis_speeds_rpm does)')
    args = parser.parse_args()
    # Every run here sets its own compliance: the Simulations are built on the eigenmodes,
    # so that none trains the configured load basis first.
    overrides = ['elastic.load_modes=0'] + list(args.set)
    config = load_sim_config(None, overrides)
    out = {'command': 'python benchmarks/elastic_basis.py ' + shlex.join(sys.argv[1:]),
           'load_average': os.getloadavg(), 'modal_error_reference': config.elastic.modal_error}
    with threadpool_limits(limits=1):
        sim = Simulation.from_config(config)
        dense = sim.compliance.matrix
        reference_op = LowRankCompliance.from_dense(dense, rel_error=config.elastic.modal_error)
        ref, forces = _run(config, reference_op, dense)
        if args.train_speeds:   # each speed's run takes --train-set too
            forces = np.vstack([_run(load_sim_config(
                None, overrides + args.train_set + [f'engine.speed_rpm={rpm}']),
                reference_op, dense)[1] for rpm in args.train_speeds])
        elif args.train_set:
            train_cfg = load_sim_config(None, overrides + args.train_set)
            forces = _run(train_cfg, reference_op, dense)[1]
        out['reference'] = ref
        for spec in args.basis:
            kind, rank = spec.split(':')
            if kind == 'eigen':
                op = LowRankCompliance.from_dense(dense, rank=int(rank))
            else:
                op = LowRankCompliance.from_loads(dense, forces, rank=int(rank))
            res, _ = _run(config, op, dense)
            res['bound_relative_2norm'] = op.relative_error
            res['figure_change_rel'] = {
                k: res['figures'][k] / ref['figures'][k] - 1.0 for k in FIGURES
                if ref['figures'][k] != 0.0}
            out[spec] = res
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
