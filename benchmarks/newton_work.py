"""
Why a rigid sub-step needs about two land solves: the Newton's work, step by step (JSON).

After two warm-up cycles of the case, one cycle is stepped and each step of one
sub-step is classed by its land solves and whether a superposition step settled it.
The start of each such step (the rates extrapolated linearly, as the stepper does)
and three other predictors are compared with the eccentricities the step converged
to, in units of solver.eccentricity_tolerance. With --why-superposition N, N steps
are run again without compiling the kernels (NUMBA_DISABLE_JIT, about 1.5 s a step)
to tell why the first superposition step failed (a node would switch, or the next
Newton step was above the tolerance) and how many LUs each land solve took.
Usage: python benchmarks/newton_work.py [--rpm 6000] [--why-superposition 80] [key=value ...]
"""

import argparse
import collections
import json
import math
import os
import shlex
import subprocess
import sys

import numpy as np


def _case(args):
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    from skirt_ros.io.config_file import load_sim_config
    config = load_sim_config(None, ['elastic.enabled=false', f'engine.speed_rpm={args.rpm}']
                             + args.overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    step = config.solver.step_deg
    inputs = [(k * step, float(model.pressure_pa(k * step)))
              for k in range(config.solver.steps_per_cycle)]
    return config, Simulation.from_config(config), inputs


def _start_errors(e, rate, dt_s, tol_m, errors):
    """Add the errors of four starts of step i from steps i-1 .. i-4 (equal steps) / tol."""
    for i in range(4, len(e)):
        e_hist = (4.0 * e[i - 1] - e[i - 2]) / 3.0     # BDF2, equal steps: coefficient 3/2
        starts = {
            'rates_linear (the stepper)': e_hist + (2 * rate[i - 1] - rate[i - 2]) * dt_s / 1.5,
            'rates_quadratic': e_hist + (3 * rate[i - 1] - 3 * rate[i - 2] + rate[i - 3])
            * dt_s / 1.5,
            'e_quadratic': 3 * e[i - 1] - 3 * e[i - 2] + e[i - 3],
            'e_cubic': 4 * e[i - 1] - 6 * e[i - 2] + 4 * e[i - 3] - e[i - 4],
        }
        for name, start in starts.items():
            errors[name].append(float(np.max(np.abs(start - e[i]))) / tol_m)


def work(args):
    """Class the steps of one cycle by their land solves; compare the starts."""
    config, sim, inputs = _case(args)
    for _ in range(2):
        for phi, p in inputs:
            sim.step(phi, p, args.rpm)
    classes = collections.Counter()
    e, rate, one_substep = [], [], []
    for phi, p in inputs:
        before = sim.solver_counts.copy()
        sim.step(phi, p, args.rpm)
        d = sim.solver_counts - before
        one = int(d[2]) == 1
        if one:
            classes[f'{int(d[1])} land solves, {"superposed" if d[5] else "exact"}'] += 1
        one_substep.append(one)
        e.append(sim.e.copy())
        rate.append(sim.e_rate.copy())
    sim.close_cycle()
    fmep_pa = sim.pop_cycle_summary().fmep_pa
    # Runs of one-sub-step steps long enough for the 4-point predictors.
    dt_s = math.radians(config.solver.step_deg) / (2.0 * math.pi * args.rpm / 60.0)
    tol_m = config.solver.eccentricity_tolerance * config.piston.radial_clearance_m
    keep = [i for i in range(len(e)) if all(one_substep[max(0, i - 4):i + 1])]
    runs, run = [], []
    for i in keep:
        if run and i != run[-1] + 1:
            runs.append(run)
            run = []
        run.append(i)
    runs.append(run)
    errors = collections.defaultdict(list)
    for run in runs:
        if len(run) >= 5:
            _start_errors(np.array(e)[run], np.array(rate)[run], dt_s, tol_m, errors)
    merged = {name: {'median': round(float(np.median(v)), 2),
                     'p10_p90': [round(float(q), 2) for q in np.percentile(v, [10, 90])],
                     'within_tolerance': round(float(np.mean(np.array(v) <= 1.0)), 3),
                     'steps': len(v)} for name, v in errors.items()}
    counts = (sim.solver_counts / (3 * len(inputs))).round(3).tolist()
    return {'fmep_pa_of_the_cycle': fmep_pa,
            'steps_of_one_substep_by_work': dict(sorted(
                classes.items(), key=lambda kv: (int(kv[0].split()[0]), kv[0]))),
            'per_step_all_cycles': dict(zip(
                ('factorizations', 'land_solves', 'substeps', 'backtracks', 'failed_starts',
                 'superposed'), counts)),
            'start_error_over_tolerance': merged}


def why_superposition(args):
    """In plain Python: why each first superposition step of N steps failed (or not)."""
    from skirt_ros.core import newton_kernel, substep_kernel
    # numpy cannot reshape an empty (0, ...) array with -1, as numba can: the rigid case.
    substep_kernel.modal_weights = lambda modes, area: (modes * area).reshape(
        modes.shape[0], area.size)
    config, sim, inputs = _case(args)
    for phi, p in inputs:
        sim.step(phi, p, args.rpm)
    found = []
    predicted = newton_kernel._predicted

    def classify(state, x, case, skirt, settings):
        out = predicted(state, x, case, skirt, settings)
        nxt = newton_kernel._newton_step(state.jacobian, -out.residual)
        size = max(abs(nxt[0]), abs(nxt[1])) * case.dt_s / case.bdf_coefficient
        found.append((bool(out.ok), float(size / settings.eccentricity_tolerance_m)))
        return out
    newton_kernel._predicted = classify
    from skirt_ros.core import land_kernel
    solve_land = land_kernel._solve_land
    lands = {'first': [], 'newton': []}

    def count(*a):
        cav, guess, dx, solved = a[7], a[8], a[12], a[14]
        before = cav.copy()
        out = solve_land(*a)
        kind = 'first' if guess and not np.any(dx != 0.0) else 'newton'
        lands[kind].append((out[2], int(np.sum(solved != before))))
        return out
    land_kernel._solve_land = count
    for phi, p in inputs[:args.why_superposition]:
        sim.step(phi, p, args.rpm)
    kept = [size for ok, size in found if ok]
    per_land = {kind: {
        'land_solves': len(v), 'lus_mean': round(float(np.mean([n for n, _ in v])), 2),
        'one_lu': sum(n == 1 for n, _ in v),
        'nodes_switched_mean': round(float(np.mean([m for _, m in v])), 1)}
        for kind, v in lands.items() if v}
    return {'lus_per_land_solve (first: a sub-step start; newton: a later trial)': per_land,
            'superposition_steps_tried': len(found),
            'a_node_would_switch': sum(not ok for ok, _ in found),
            'sets_kept': len(kept),
            'sets_kept_and_next_step_within_tolerance': int(sum(s <= 1.0 for s in kept)),
            'next_step_over_tolerance_when_sets_kept_p50_p90': [
                round(float(q), 4) for q in np.percentile(kept, [50, 90])] if kept else []}


def main(argv=None):
    """Print the JSON of work (and of why_superposition with --why-superposition)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--rpm', type=float, default=6000.0)
    parser.add_argument('--why-superposition', type=int, default=0, metavar='N')
    parser.add_argument('--_python', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('overrides', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    if args._python:
        print(json.dumps(why_superposition(args)))
        return 0
    out = {'command': shlex.join(['python', 'benchmarks/newton_work.py']
                                 + (sys.argv[1:] if argv is None else argv)),
           'rpm': args.rpm, 'overrides': args.overrides, **work(args)}
    if args.why_superposition:
        env = dict(os.environ, NUMBA_DISABLE_JIT='1')
        cmd = [sys.executable, __file__, '--_python', '--rpm', str(args.rpm),
               '--why-superposition', str(args.why_superposition), *args.overrides]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        out['why_superposition_failed'] = json.loads(done.stdout)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
