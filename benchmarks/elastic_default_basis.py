"""
The default elastic basis against the converged skirt, on cases it was and was not trained on.

For each case, the basis Simulation.from_config builds (the load basis of the design,
trained at the reference operating point and cached), the eigenmodes within
elastic.modal_error and N eigenmodes (default 192, the converged stand-in for the dense
compliance) each run the case to periodic. It prints, per case and basis, the largest
deformation error against the dense C on the case's own loads and the cycle figures
(JSON), and each figure's change against the N eigenmodes.
Usage: python benchmarks/elastic_default_basis.py [--converged-modes 192]
       [--case NAME KEY=VALUE ...]
"""

import argparse
import json
import os
import shlex
import sys

from elastic_basis import _run
from skirt_ros.core.elastic.operators import LowRankCompliance
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from threadpoolctl import threadpool_limits

CASES = {
    'SAE-30, 1000 rpm': [],
    'SAE-20, 1000 rpm': ['oil.name=SAE-20'],
    'SAE-50, 1000 rpm': ['oil.name=SAE-50'],
    'SAE-20, 6000 rpm': ['oil.name=SAE-20', 'engine.speed_rpm=6000'],
    'SAE-50, 4200 rpm, 700 J, liner 150 C at TDC': [
        'oil.name=SAE-50', 'engine.speed_rpm=4200', 'pressure_model.heat_release_j=700',
        'thermal.liner_temperature_tdc_c=150'],
    '10 um barrel rise, 3000 rpm': ['piston.profile.rise_m=10e-6', 'engine.speed_rpm=3000'],
}
FIGURES = ('fmep_pa', 'mean_power_loss_w', 'min_moft_m', 'max_hydrodynamic_pressure_pa',
           'max_contact_pressure_pa')


def _case(sets, converged_modes):
    """Return {basis: result} of one case (its --set overrides)."""
    default = Simulation.from_config(load_sim_config(None, sets)).compliance
    eigen_cfg = load_sim_config(None, ['elastic.load_modes=0'] + sets)
    dense = Simulation.from_config(eigen_cfg).compliance.matrix
    bases = {'default': default,
             'eigenmodes': LowRankCompliance.from_dense(
                 dense, rel_error=eigen_cfg.elastic.modal_error),
             f'eigen:{converged_modes}': LowRankCompliance.from_dense(dense,
                                                                     rank=converged_modes)}
    row = {}
    for name, op in bases.items():
        res, _ = _run(eigen_cfg, op, dense)
        row[name] = {k: res[k] for k in ('modes', 'converged', 'cycles',
                                         'deformation_error_max_m',
                                         'deformation_error_rel_to_largest')}
        row[name]['figures'] = {k: res['figures'][k] for k in FIGURES}
    ref = row[f'eigen:{converged_modes}']['figures']
    for name in bases:
        row[name]['change_against_converged'] = {
            k: row[name]['figures'][k] / ref[k] - 1.0 for k in FIGURES if ref[k] != 0.0}
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--converged-modes', type=int, default=192)
    parser.add_argument('--case', nargs='+', action='append', metavar=('NAME', 'KEY=VALUE'),
                        help='a case of your own instead of the built-in ones')
    args = parser.parse_args()
    cases = {c[0]: c[1:] for c in args.case} if args.case else CASES
    out = {'command': 'python benchmarks/elastic_default_basis.py ' + shlex.join(sys.argv[1:]),
           'load_average': os.getloadavg()}
    with threadpool_limits(limits=1):
        for name, sets in cases.items():
            out[name] = _case(list(sets), args.converged_modes)
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
