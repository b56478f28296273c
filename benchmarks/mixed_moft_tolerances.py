"""
The minimum film of a mixed-lubrication design against the solver's tolerances (JSON).

The case of test_flow_factor_kernel's superposition test: 16 x 12 nodes, Greenwood-Tripp
contact, Patir-Cheng flow factors (gamma 1/9, rough skirt), the rigid skirt, 2 cycles. For exact land
solves and for superposition steps, each solver.eccentricity_tolerance given, it prints
the last cycle's min MOFT, FMEP, peak film pressure and land solves (docs/RHEOLOGY.md,
"The minimum film of this mixed case").
Usage: python benchmarks/mixed_moft_tolerances.py [--tolerances 2e-4,1e-4,5e-5,2e-5,1e-5]
"""

import argparse
import json
import time

from skirt_ros.core.config import SimConfig
from skirt_ros.core.newton_kernel import LAND_SOLVES
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

CASE = {'grid.n_axial': 16, 'grid.n_circumferential': 6, 'contact.model': 'greenwood_tripp',
        'reynolds.flow_factors': 'patir_cheng', 'reynolds.surface_pattern_gamma': 1.0 / 9.0,
        'reynolds.skirt_roughness_variance_ratio': 1.0}


def _row(superposition, tolerance):
    """Run the case's 2 cycles; return the last cycle's figures and the land solves."""
    cfg = SimConfig.from_flat({**CASE, 'solver.superposition_steps': superposition,
                               'solver.eccentricity_tolerance': tolerance})
    sim = Simulation(cfg)
    run = run_cycles(cfg, CylinderPressureModel(cfg.engine, cfg.pressure_model), cycles=2,
                     simulation=sim)
    last = run.cycles[-1]
    return {'superposition_steps': superposition, 'eccentricity_tolerance': tolerance,
            'min_moft_m': last.min_moft_m, 'fmep_pa': last.fmep_pa,
            'max_hydrodynamic_pressure_pa': last.max_hydrodynamic_pressure_pa,
            'land_solves': int(sim.solver_counts[LAND_SOLVES]),
            'failure_reason': run.failure_reason}


def main(argv=None):
    """Run both solvers at each tolerance; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--tolerances', default='2e-4,1e-4,5e-5,2e-5,1e-5')
    args = parser.parse_args(argv)
    tolerances = [float(t) for t in args.tolerances.split(',')]
    rows = [_row(sup, t) for sup in (False, True) for t in tolerances]
    print(json.dumps({
        'command': 'python benchmarks/mixed_moft_tolerances.py --tolerances ' + args.tolerances,
        'utc': time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime()), 'rows': rows}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
