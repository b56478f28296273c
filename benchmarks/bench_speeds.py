"""
The solver's cost across bench speeds: `skirt bench --rpm` rigid and elastic, and its floor.

Runs `skirt bench --rpm R [--rigid]` for each speed, rigid and elastic alternating in
the same minutes (the shared machine drifts about 2x), and times the floor of a step:
one band LU and one solve per land per sub-step (benchmarks/bench_band_lu.py), with
the step's own sub-step count, and that floor with the films' right-hand sides solved
once (the 2 rates; elastic: and the modes, one block solve). Prints JSON: per speed
and model the wall and CPU ms per step, the real-time factor and the step's budget,
the work per step, the floors and the ratio of the step to them; the load average
before and after, the UTC times and the command.
Usage: python benchmarks/bench_speeds.py [--rpm 1000,2000,...] [--cycles 3]
"""

import argparse
import datetime
import json
import os
import shlex
import subprocess
import sys

LANDS = 2     # thrust and anti-thrust: two band systems per land solve


def _json_of(cmd):
    """Run a command that prints JSON on stdout; return it parsed."""
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f'{shlex.join(cmd)} failed ({done.returncode}): {done.stderr[-400:]}')
    return json.loads(done.stdout[done.stdout.index('{'):])


def _floor(rhs):
    """Band LU, one solve and a block solve of rhs right-hand sides for one land [us]."""
    return _json_of([sys.executable, os.path.join(os.path.dirname(__file__), 'bench_band_lu.py'),
                     '--rhs', str(rhs)])


def main(argv=None):
    """Run the speeds; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--rpm', default='1000,2000,3000,4000,5000,6000,7000',
                        help='comma-separated engine speeds')
    parser.add_argument('--cycles', type=int, default=3, help='timed cycles per run')
    parser.add_argument('--modes', type=int, default=None,
                        help="elastic unknowns for the block solve's floor (default: the "
                        "default's elastic.load_modes)")
    args = parser.parse_args(argv)
    if args.modes is None:
        from skirt_ros.core.config import SimConfig
        args.modes = SimConfig.from_flat({}).elastic.load_modes
    speeds = [float(r) for r in args.rpm.split(',')]
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = os.getloadavg()
    lu = _floor(2 + args.modes)
    rows = []
    for rpm in speeds:
        for model in ('rigid', 'elastic'):
            cmd = [sys.executable, '-m', 'skirt_ros.cli.main', 'bench', '--rpm', f'{rpm:g}',
                   '--cycles', str(args.cycles), '--json', '-']
            if model == 'rigid':
                cmd.append('--rigid')
            b = _json_of(cmd)
            # The floor: per sub-step, each land factorised once and solved once.
            floor_ms = b['substeps_per_step'] * LANDS * (lu['factor_us'] + lu['solve_us']) / 1e3
            # ... and the films' right-hand sides once (2 rates; elastic: + the modes).
            films_us = 2 * lu['solve_us'] if model == 'rigid' else lu['block_solve_us']
            films_floor_ms = floor_ms + b['substeps_per_step'] * LANDS * films_us / 1e3
            rows.append({
                'speed_rpm': rpm, 'model': model,
                'ms_per_step': b['ms_per_step'], 'ms_per_step_min': b['ms_per_step_min'],
                'cpu_ms_per_step': b['cpu_ms_per_step'],
                'real_time_factor': b['real_time_factor'],
                # One step's engine time: what skirt bench divides by for the factor.
                'ms_per_step_for_real_time': b['ms_per_step'] * b['real_time_factor'],
                'substeps_per_step': b['substeps_per_step'],
                'land_solves_per_step': b['land_solves_per_step'],
                'factorizations_per_step': b['factorizations_per_step'],
                'floor_ms_per_step': floor_ms,
                'step_over_floor': b['ms_per_step'] / floor_ms,
                'floor_with_films_ms_per_step': films_floor_ms,
                'step_over_floor_with_films': b['ms_per_step'] / films_floor_ms,
                'command': b['command'],
            })
            print(f'{rpm:g} rpm {model}: {b["ms_per_step"]:.3f} ms per step', file=sys.stderr)
    print(json.dumps({
        'command': 'python benchmarks/bench_speeds.py ' + shlex.join(
            sys.argv[1:] if argv is None else argv),
        'utc_start': started.strftime('%Y-%m-%d %H:%M:%S'),
        'utc_end': datetime.datetime.now(datetime.timezone.utc).strftime('%H:%M:%S'),
        'load_average_before': load_before, 'load_average_after': os.getloadavg(),
        'band_lu': lu,
        'rows': rows,
    }, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
