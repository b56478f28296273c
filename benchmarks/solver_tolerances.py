"""
A case's cycle figures against the solver's tolerances: exact land solves and superposition steps (JSON).

For each solver.eccentricity_tolerance given, the case runs --cycles cycles with exact
land solves (solver.superposition_steps=false) and with superposition steps, and the
last cycle's figures (check_cycle_figures.run_case: FMEP, min MOFT, peak pressures, ...)
and the run's land solves are printed.
The case is the packaged configuration with the overrides given; --mixed is the flow-factor
superposition test's mixed design instead (16 x 12 nodes, Greenwood-Tripp contact,
Patir-Cheng flow factors with gamma 1/9 and a rough skirt, the rigid skirt, 2 cycles;
docs/RHEOLOGY.md, "The minimum film of this mixed case").
Usage: python benchmarks/solver_tolerances.py [--mixed] [--tolerances 1e-4,2e-5,1e-5]
       [--cycles 3] [key=value ...]
"""

import argparse
import json
import time

from check_cycle_figures import run_case
from skirt_ros.core.newton_kernel import LAND_SOLVES

MIXED = ['grid.n_axial=16', 'grid.n_circumferential=6', 'contact.model=greenwood_tripp',
         'reynolds.flow_factors=patir_cheng', f'reynolds.surface_pattern_gamma={1.0 / 9.0!r}',
         'reynolds.skirt_roughness_variance_ratio=1.0', 'elastic.enabled=false']


def _row(overrides, superposition, tolerance, cycles):
    """Run the case (check_cycle_figures.run_case); return its last cycle's figures and work."""
    case = run_case(overrides + [f'solver.superposition_steps={str(superposition).lower()}',
                                 f'solver.eccentricity_tolerance={tolerance!r}'], cycles)
    return {'superposition_steps': superposition, 'eccentricity_tolerance': tolerance,
            **case['cycles'][-1], 'land_solves': case['solver_counts'][LAND_SOLVES],
            'failure_reason': case['failure_reason']}


def main(argv=None):
    """Run both solvers at each tolerance; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--mixed', action='store_true', help='the mixed design, 2 cycles')
    parser.add_argument('--tolerances', default='1e-4,2e-5,1e-5')
    parser.add_argument('--cycles', type=int, default=None, help='default 3 (--mixed: 2)')
    parser.add_argument('overrides', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    overrides = (MIXED if args.mixed else []) + args.overrides
    cycles = args.cycles or (2 if args.mixed else 3)
    tolerances = [float(t) for t in args.tolerances.split(',')]
    rows = [_row(overrides, sup, t, cycles) for sup in (False, True) for t in tolerances]
    print(json.dumps({
        'command': 'python benchmarks/solver_tolerances.py ' + ' '.join(
            (['--mixed'] if args.mixed else []) + ['--tolerances', args.tolerances,
                                                    '--cycles', str(cycles)] + args.overrides),
        'utc': time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime()), 'overrides': overrides,
        'rows': rows}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
