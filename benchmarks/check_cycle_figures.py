"""
Cycle figures of a few cases, to check that a change of the stepper keeps the numbers (JSON).

Runs each case's first cycles in-process (core.runner.run_cycles, as `skirt sim
--cycles N` does) and prints their FMEP, friction work, mean power, min MOFT,
largest hydrodynamic and contact pressure and periodic residual, with the
solver's work counters. With --reference FILE (the JSON of an earlier run,
e.g. of main), also prints each figure's largest relative difference and
exits 1 when one exceeds --tolerance (0.1 %).
With --set KEY=VALUE (repeatable) every case runs with that override too, e.g. a
solver tolerance against a run with a tighter one.
Usage: python benchmarks/check_cycle_figures.py [--cycles 3] [--reference ref.json]
       [--set KEY=VALUE ...]
"""

import argparse
import json
import math
import sys

from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config

# name: overrides of the packaged config/skirt.yaml.
CASES = {
    'rigid_1000rpm': ['elastic.enabled=false', 'engine.speed_rpm=1000'],
    'rigid_6000rpm': ['elastic.enabled=false', 'engine.speed_rpm=6000'],
    'elastic_1000rpm': ['engine.speed_rpm=1000'],
    'rigid_sae50_flat_profile': ['elastic.enabled=false', 'oil.name=SAE-50',
                                 'piston.profile.rise_m=0'],
    # BDF2's error estimate on: some steps are redone with more sub-steps.
    'rigid_time_error': ['elastic.enabled=false', 'solver.time_error_tolerance=0.001'],
}
FIGURES = ('fmep_pa', 'friction_work_j', 'mean_power_loss_w', 'min_moft_m',
           'max_hydrodynamic_pressure_pa', 'max_contact_pressure_pa', 'periodic_residual')


def run_case(overrides, cycles):
    """Return the figures of each cycle of one case and the work counters of the run."""
    config = load_sim_config(None, overrides)
    sim = Simulation.from_config(config)
    pressure = CylinderPressureModel(config.engine, config.pressure_model)
    result = run_cycles(config, pressure, cycles=cycles, simulation=sim)
    return {
        'cycles': [{k: float(getattr(c, k)) for k in FIGURES} for c in result.cycles],
        'failure_reason': result.failure_reason,
        'solver_counts': [int(n) for n in sim.solver_counts],
    }


def relative_difference(a, b):
    """|a - b| / |b|; 0 when both are equal (NaN included), inf when b is 0 and a is not."""
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    return abs(a - b) / abs(b) if b != 0.0 else math.inf


def compare(result, reference):
    """Largest relative difference of each figure over the cycles of each case."""
    out = {}
    for name, case in result.items():
        ref = reference.get(name)
        if ref is None or len(ref['cycles']) != len(case['cycles']):
            out[name] = {'error': 'no reference with as many cycles'}
            continue
        out[name] = {k: max(relative_difference(c[k], r[k])
                            for c, r in zip(case['cycles'], ref['cycles']))
                     for k in FIGURES}
    return out


def main(argv=None):
    """Run the cases; print JSON; exit 1 if a figure differs from the reference."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--cycles', type=int, default=3)
    parser.add_argument('--case', action='append', choices=sorted(CASES),
                        help='run only this case (repeatable; default: all)')
    parser.add_argument('--reference', metavar='JSON',
                        help='an earlier run of this script to compare with')
    parser.add_argument('--tolerance', type=float, default=1e-3,
                        help='largest relative difference allowed (default 0.1 %%)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='an override for every case (repeatable)')
    args = parser.parse_args(argv)
    names = args.case or list(CASES)
    result = {name: run_case(CASES[name] + args.set, args.cycles) for name in names}
    out = {'cases': result, 'overrides': args.set}
    rc = 0
    if args.reference:
        with open(args.reference) as f:
            reference = json.load(f)['cases']
        diff = compare(result, reference)
        worst = max((v for d in diff.values() for v in d.values()
                     if isinstance(v, float)), default=math.inf)
        errors = [d for d in diff.values() if 'error' in d]
        out['relative_difference'] = diff
        out['largest_relative_difference'] = worst
        out['identical'] = worst == 0.0 and not errors
        rc = 1 if errors or worst > args.tolerance else 0
    print(json.dumps(out, indent=1))
    return rc


if __name__ == '__main__':
    sys.exit(main())
