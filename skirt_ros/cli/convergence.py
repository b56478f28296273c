"""
Grid, time-step and tolerance convergence of the cycle results (a table anyone can rerun).

Four studies from the same configuration: grids coarse / default / fine
with the configured stepping; the circumferential nodes alone (the axial ones
kept), which is where the default grid is leanest; the configured stepping
(finer in the firing window) beside uniform steps of 5, 2.5, 1 and 0.5 deg
(solver sub-steps inside the 5 deg cadence) on the default grid; and the
superposition steps' solver.pressure_tolerance, loose to tight. Each case
runs until periodic; the table gives each figure and its difference from the
finest (tightest) case of its study, and the land solves per step it took.
"""

from concurrent.futures import ProcessPoolExecutor
import sys

from skirt_ros.cli.json_output import check_json_path, write_json
from skirt_ros.cli.number_lists import number_list
from skirt_ros.cli.sim import add_config_arguments, integer_at_least, load_case
from skirt_ros.core.config import ConfigError
from skirt_ros.core.newton_kernel import LAND_SOLVES
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation

FIGURES = ('min_moft_m', 'max_hydrodynamic_pressure_pa', 'mean_power_loss_w', 'fmep_pa')
STUDIES = ('grid', 'circumferential', 'time', 'tolerance')


def add_arguments(parser):
    """Add the options of `skirt convergence`."""
    add_config_arguments(parser)
    parser.add_argument('--grid-factors', default='0.5,1,2',
                        help='grid refinement factors of the grid study (default 0.5,1,2)')
    parser.add_argument('--circumferential-factors', default='0.5,1,2,4',
                        help='refinement factors of the circumferential nodes alone '
                        '(default 0.5,1,2,4)')
    parser.add_argument('--substeps', default='1,2,5,10',
                        help='sub-steps per cadence step of the time study (default 1,2,5,10)')
    parser.add_argument('--pressure-tolerances', default='1e-3,5e-4,1e-4,1e-5',
                        help='solver.pressure_tolerance values of the tolerance study, the '
                        'tightest last (default 1e-3,5e-4,1e-4,1e-5)')
    parser.add_argument('--studies', default=','.join(STUDIES),
                        help=f'the studies to run (default {",".join(STUDIES)})')
    parser.add_argument('--jobs', type=integer_at_least(1), default=2,
                        help='cases run in parallel')
    parser.add_argument('--json', metavar='PATH', help='write the table as JSON')
    parser.add_argument('--markdown', metavar='PATH', help='write the table as Markdown')


def _case(args):
    """Run one case until periodic; return its last-cycle figures."""
    config, pressure, label, study = args
    sim = Simulation.from_config(config)
    result = run_cycles(config, pressure, until_periodic=True, simulation=sim)
    last = result.cycles[-1]
    steps = len(result.cycles) * config.solver.steps_per_cycle
    row = {'study': study, 'case': label, 'cycles': len(result.cycles),
           'periodic': bool(last.periodic), 'steps_per_second': result.steps_per_second,
           'land_solves_per_step': float(sim.solver_counts[LAND_SOLVES]) / steps}
    row.update({k: float(getattr(last, k)) for k in FIGURES})
    return row


def _factors(text, option, whole=False):
    """Return the comma-separated numbers of an option, each > 0 (whole: integers)."""
    values = []
    for part, value in number_list(text):
        if not value > 0 or (whole and value != int(value)):
            kind = 'an integer >= 1' if whole else 'a number > 0'
            raise ValueError(f'{option} {text!r}: {part!r} is not {kind}')
        values.append(value)
    return values


def _grid_case(base, pressure, f_axial, f_circ, study):
    """(config, pressure, label, study) of the base grid refined by f_axial x f_circ."""
    na = max(4, int(round(base.grid.n_axial * f_axial)))
    nc = max(4, int(round(base.grid.n_circumferential * f_circ)))
    cfg = base.updated({'grid.n_circumferential': nc, 'grid.n_axial': na})
    return (cfg, pressure, f'grid {na} x {2 * nc}', study)


def _cases(base, pressure, studies, grid_factors, circumferential_factors, substeps,
           tolerances):
    """(config, pressure, label, study) of every case of the studies named."""
    cases = []
    if 'grid' in studies:
        cases += [_grid_case(base, pressure, f, f, 'grid') for f in grid_factors]
    if 'circumferential' in studies:
        cases += [_grid_case(base, pressure, 1.0, f, 'circumferential')
                  for f in circumferential_factors]
    if 'time' in studies:
        # The configured stepping (finer in the firing window), against the uniform steps.
        cases.append((base, pressure, 'configured steps', 'time'))
        for n in substeps:
            cfg = base.updated({'solver.substeps': n, 'solver.firing_substeps': n})
            step = base.solver.step_deg / n
            cases.append((cfg, pressure, f'step {step:g} deg', 'time'))
    if 'tolerance' in studies:
        for t in tolerances:
            cfg = base.updated({'solver.pressure_tolerance': t})
            cases.append((cfg, pressure, f'pressure_tolerance {t:g}', 'tolerance'))
    return cases


def _studies(text):
    """Return the studies named in a comma-separated list (each one of STUDIES)."""
    names = [part.strip() for part in text.split(',')]
    for name in names:
        if name not in STUDIES:
            raise ValueError(f'--studies {text!r}: {name!r} is not one of {", ".join(STUDIES)}')
    return names


def _with_differences(rows):
    """Add each figure's relative difference from the finest case of its study."""
    for study in STUDIES:
        group = [r for r in rows if r['study'] == study]
        if not group:
            continue
        finest = group[-1]
        for r in group:
            for k in FIGURES:
                r[f'{k}_rel_diff'] = (r[k] - finest[k]) / abs(finest[k]) if finest[k] else 0.0
    return rows


def markdown(rows):
    """Return the table as Markdown."""
    head = '| study | case | cycles | ' + ' | '.join(FIGURES) + ' | land solves per step |'
    lines = [head, '|' + '---|' * (4 + len(FIGURES))]
    for r in rows:
        cells = [f"{r[k]:.4g} ({100 * r[k + '_rel_diff']:+.2f} %)" for k in FIGURES]
        cells.append(f"{r['land_solves_per_step']:.2f}")
        lines.append(f"| {r['study']} | {r['case']} | {r['cycles']} | " + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def run(args):
    """Run `skirt convergence`; print the table."""
    problem = check_json_path(args.json)
    if problem:
        print(f'skirt convergence: {problem}', file=sys.stderr)
        return 2
    case = load_case(args, 'convergence')
    if case is None:
        return 2
    base, pressure = case
    try:
        grid_factors = _factors(args.grid_factors, '--grid-factors')
        circumferential = _factors(args.circumferential_factors, '--circumferential-factors')
        substeps = [int(x) for x in _factors(args.substeps, '--substeps', whole=True)]
        tolerances = _factors(args.pressure_tolerances, '--pressure-tolerances')
        cases = _cases(base, pressure, _studies(args.studies), grid_factors, circumferential,
                       substeps, tolerances)
    except (ConfigError, ValueError, OSError) as err:
        print(f'skirt convergence: {err}', file=sys.stderr)
        return 2
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = _with_differences(list(pool.map(_case, cases)))
    table = markdown(rows)
    print(table)
    print('\ncommand: skirt convergence ' + ' '.join(sys.argv[2:]))
    if args.json:
        write_json(args.json, rows)
    if args.markdown:
        with open(args.markdown, 'w') as f:
            f.write(table + '\n')
    return 0
