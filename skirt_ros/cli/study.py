"""
The paper's study: the oils compared, the Stribeck curve, FMEP against C_f, the paper.

`skirt study oils` tables and plots each oil against crank angle, with film
snapshots; `skirt study stribeck` plots the effective friction coefficient against
the Stribeck number; `skirt study cf` tables FMEP against the boundary friction
coefficient; `skirt study sensitivity` moves each open input to the ends of its
plausible range; `skirt study paper` sets our results beside Kellaci et al. (2010):
Table 3, its figures and its text's claims (docs/PAPER.md). Cases run in parallel
and are cached (docs/STUDY.md).
"""

from pathlib import Path
import sys
import time

import numpy as np

from skirt_ros.cli.number_lists import number_list
from skirt_ros.cli.sim import add_config_arguments, config_from_args, pressure_from_args
from skirt_ros.core.config import ConfigError
from skirt_ros.io.config_file import load_oils, parse_override
from skirt_ros.study import plots, reports, stribeck, tables
from skirt_ros.study.cache import ResultCache
from skirt_ros.study.cases import make_case, pressure_spec
from skirt_ros.study.execute import default_jobs, run_cases, SchedulerError, StudyError, StudyPool
from skirt_ros.study.film_viscosity import with_film_viscosity
from skirt_ros.study.labels import case_title
from skirt_ros.study.progress import CaseProgress
from skirt_ros.study.sensitivity import INPUT_BY_SLUG
from skirt_ros.study.sensitivity import OPEN_INPUTS
from skirt_ros.study.table3 import PAPER_OILS

DEFAULT_OILS = 'SAE-20,SAE-30,SAE-50'
DEFAULT_SNAPSHOTS = '345,560'
# 0.02 to 0.20 through the paper's 0.15 (whose cases the oils study has already run).
DEFAULT_CF_VALUES = '0.02,0.05,0.1,0.15,0.2'
CF_KEY = 'contact.boundary_friction_coefficient'
# The paper study's C_f figure: one oil at C_f values beside the paper's 0.15.
PAPER_CF_OIL = 'SAE-30'
PAPER_CF_VALUES = '0.05,0.1,0.2'


class UsageError(ValueError):
    """A bad command-line value; the message names the option and the allowed values."""


def _add_common(parser):
    add_config_arguments(parser)
    parser.add_argument('--oils', default=DEFAULT_OILS,
                        help=f'comma-separated oil names (default {DEFAULT_OILS})')
    parser.add_argument('--out', default='out/study',
                        help='output directory (default out/study); each study writes '
                        'into its own sub-directory')
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--cycles', type=int, help='run exactly N cycles per case')
    group.add_argument('--until-periodic', action='store_true',
                       help='run each case until periodic, at most solver.max_cycles '
                       '(the default)')
    parser.add_argument('--jobs', type=int,
                        help=f'cases run at once on this machine (default: its cores, '
                        f'{default_jobs()} here)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='run the cases on this Dask scheduler, e.g. tcp://host:8786')
    parser.add_argument('--cache-dir', help='case cache (default OUT/cache)')
    parser.add_argument('--no-cache', action='store_true',
                        help='neither read nor write the case cache')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def add_arguments(parser):
    """Add the three studies and their options."""
    sub = parser.add_subparsers(dest='study', required=True, metavar='STUDY')
    p = sub.add_parser('oils', help='table, plots against crank angle and film snapshots')
    _add_common(p)
    p.add_argument('--snapshot-deg', default=DEFAULT_SNAPSHOTS,
                   help=f'crank angles of the film snapshots (default {DEFAULT_SNAPSHOTS})')
    p = sub.add_parser('stribeck', help='friction coefficient against the Stribeck number')
    _add_common(p)
    p = sub.add_parser('cf', help='FMEP against the boundary friction coefficient')
    _add_common(p)
    p.add_argument('--cf-values', default=DEFAULT_CF_VALUES,
                   help=f'boundary friction coefficients to run (default {DEFAULT_CF_VALUES})')
    p = sub.add_parser('sensitivity', help='Table 3 figures at the ends of each open input')
    _add_common(p)
    slugs = ','.join(item.slug for item in OPEN_INPUTS)
    p.add_argument('--inputs', default=slugs, help=f'open inputs to vary (default all: {slugs})')
    p = sub.add_parser('paper', help='Kellaci et al. (2010): Table 3, figures and claims')
    _add_common(p)
    p.add_argument('--snapshot-deg', default=DEFAULT_SNAPSHOTS,
                   help=f'crank angles of the film snapshots (default {DEFAULT_SNAPSHOTS})')
    p.add_argument('--cf-values', default=PAPER_CF_VALUES,
                   help=f'C_f values of the {PAPER_CF_OIL} friction figure beside the '
                   f'configured one (default {PAPER_CF_VALUES})')


def parse_oils(text, known):
    """Return the list of oil names in text; UsageError names the allowed ones."""
    names = [n.strip() for n in text.split(',') if n.strip()]
    allowed = list(known) + ['custom']
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        what = f'unknown oil {bad[0]!r}' if bad else 'no oil given'
        raise UsageError(f'--oils {text!r}: {what}; allowed: {", ".join(allowed)}')
    if len(set(names)) != len(names):
        raise UsageError(f'--oils {text!r}: each oil may appear once')
    return names


def parse_numbers(text, option, low, high, high_open=False):
    """Return the distinct numbers of a comma-separated list, each in [low, high]."""
    values = []
    for part, value in number_list(text):
        if not (low <= value <= high) or (high_open and value == high):
            end = ')' if high_open else ']'
            raise UsageError(f'{option} {text!r}: {part!r} is not a number in '
                             f'[{low:g}, {high:g}{end}')
        values.append(value)
    if len(set(values)) != len(values):
        raise UsageError(f'{option} {text!r}: each value may appear once')
    return values


def _refuse(args, key, flag, advice):
    """Refuse a shorthand flag or --set of a key that the study itself varies."""
    if getattr(args, flag) is not None:
        raise UsageError(f'--{flag}: {advice}')
    for text in args.set:
        if parse_override(text)[0] == key:
            raise UsageError(f'--set {key}: {advice}')


def _check_run_options(args):
    if args.cycles is not None and args.cycles < 1:
        raise UsageError(f'--cycles {args.cycles}: must be an integer >= 1')
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f'--jobs {args.jobs}: must be an integer >= 1')
    if args.jobs is not None and args.scheduler:
        raise UsageError('--jobs: not used with --scheduler (the workers of the cluster set '
                         'the parallelism); give one of them')


def parse_inputs(text):
    """Return the OpenInputs named in text; UsageError names the allowed ones."""
    names = [n.strip() for n in text.split(',') if n.strip()]
    bad = [n for n in names if n not in INPUT_BY_SLUG]
    if not names or bad:
        what = f'unknown input {bad[0]!r}' if bad else 'no input given'
        raise UsageError(f'--inputs {text!r}: {what}; allowed: {", ".join(INPUT_BY_SLUG)}')
    return [INPUT_BY_SLUG[n] for n in dict.fromkeys(names)]


def plan_cases(args):
    """Validate the options and return the cases of the study named by args.study."""
    _check_run_options(args)
    _refuse(args, 'oil.name', 'oil', 'a study runs several oils; give them with --oils, '
            f'e.g. --oils {DEFAULT_OILS}')
    if args.study == 'cf':
        _refuse(args, CF_KEY, 'cf', f'the cf study varies {CF_KEY}; give its values with '
                '--cf-values, e.g. --cf-values 0.05,0.1,0.15')
    oils_table = load_oils()
    oils = parse_oils(args.oils, oils_table)
    config = config_from_args(args)
    base = config.to_flat()
    common = {'cycles': args.cycles, 'until_periodic': args.cycles is None,
              'pressure': pressure_spec(pressure_from_args(args, config))}
    if args.study == 'cf':
        values = parse_numbers(args.cf_values, '--cf-values', 0.0, 1.0)
        return [make_case(base, oils_table, oil=oil, changes={CF_KEY: cf},
                          label=f'{oil} cf={cf:g}', tags={'cf': cf}, **common)
                for oil in oils for cf in values]
    # oils, stribeck, sensitivity and paper share these cases (and their cache entries).
    plain = [make_case(base, oils_table, oil=oil, keep_fields=True, **common) for oil in oils]
    if args.study == 'sensitivity':
        return plain + [
            make_case(base, oils_table, oil=oil, changes=item.changes(end, base),
                      label=f'{oil} {item.slug} {end}',
                      tags={'input': item.slug, 'end': end}, **common)
            for item in parse_inputs(args.inputs) for end in ('low', 'high') for oil in oils]
    if args.study == 'paper':
        if sorted(oils) != sorted(PAPER_OILS):
            raise UsageError(f"--oils {args.oils!r}: the paper study runs the paper's oils, "
                             + ','.join(PAPER_OILS))
        values = parse_numbers(args.cf_values, '--cf-values', 0.0, 1.0)
        return plain + [make_case(base, oils_table, oil=PAPER_CF_OIL, changes={CF_KEY: cf},
                                  label=f'{PAPER_CF_OIL} cf={cf:g}', tags={'cf': cf}, **common)
                        for cf in values if cf != float(base[CF_KEY])]
    return plain


def write_oils(out, cases, results, args, figures):
    """Write and print the oils table; queue the crank-angle plots and snapshots on figures."""
    snapshots = parse_numbers(args.snapshot_deg, '--snapshot-deg', 0.0, 720.0, high_open=True)
    labels = [c.label for c in cases]
    rows = [tables.summary_row(r, oil=c.label) for c, r in zip(cases, results)]
    series = [with_film_viscosity(c, r) for c, r in zip(cases, results)]
    files = [out / 'oils.csv', out / 'oils_last_cycle.csv']
    tables.write_csv(files[0], tables.OIL_COLUMNS, rows)
    tables.write_csv(files[1], tables.STEP_COLUMNS,
                     [row for label, s in zip(labels, series)
                      for row in tables.step_rows(label, s)])
    print(tables.format_table(tables.OIL_COLUMNS, rows))
    curves = list(zip(labels, series))
    title = case_title(cases[0].flat, labels)
    for stem, names in plots.CRANK_ANGLE_FIGURES.items():
        files += figures.add(plots.crank_angle_figure, (names, curves, 'last cycle: ' + title),
                             out / f'{stem}.png')
    for target in snapshots:
        entries = []
        for label, result in zip(labels, results):
            fields = dict(result.fields, crank_angle_deg=result.series['crank_angle_deg'])
            entries.append((label, fields, plots.nearest_step(fields['crank_angle_deg'],
                                                              target)))
        files += figures.add(plots.snapshot_figure, (target, entries, title),
                             out / f'snapshot_{target:g}deg.png')
    return files


def write_stribeck(out, cases, results, args, figures):
    """Write and print the Stribeck points, the regime bands and the plot."""
    rows, curves, all_s, all_regimes = [], [], [], []
    for case, result in zip(cases, results):
        s = result.series
        share = stribeck.contact_share(s['contact_load_n'], s['normal_load_n'])
        regimes = stribeck.classify(share)
        keep = stribeck.plottable(s['stribeck_number'], s['friction_coefficient'])
        columns = ('crank_angle_deg', 'stribeck_number', 'friction_coefficient',
                   'contact_load_n', 'normal_load_n')
        for i in np.flatnonzero(keep):
            rows.append({'oil': case.label, **{k: float(s[k][i]) for k in columns},
                         'contact_share': float(share[i]), 'regime': regimes[i]})
        curves.append((case.label, s['stribeck_number'][keep], s['friction_coefficient'][keep]))
        all_s.append(s['stribeck_number'][keep])
        all_regimes.append(regimes[keep])
    edges = stribeck.band_edges(np.concatenate(all_s), np.concatenate(all_regimes))
    point_columns = ('oil', 'crank_angle_deg', 'stribeck_number', 'friction_coefficient',
                     'contact_load_n', 'normal_load_n', 'contact_share', 'regime')
    band_rows = [{'regime': name, 'stribeck_from': left, 'stribeck_to': right}
                 for name, left, right in stribeck.bands(edges, 0.0, float('inf'))]
    files = [out / 'stribeck.csv', out / 'stribeck_bands.csv']
    tables.write_csv(files[0], point_columns, rows)
    tables.write_csv(files[1], ('regime', 'stribeck_from', 'stribeck_to'), band_rows)
    counts = [{'oil': c.label, **{name: sum(r['regime'] == name for r in rows
                                            if r['oil'] == c.label)
                                  for name in stribeck.REGIMES}} for c in cases]
    print(tables.format_table(('oil',) + stribeck.REGIMES, counts))
    print(tables.format_table(('regime', 'stribeck_from', 'stribeck_to'), band_rows))
    print(f'steps outside the band of their regime: {edges["misclassified_steps"]}')
    title = case_title(cases[0].flat, [c.label for c in cases])
    files += figures.add(plots.stribeck_figure, (curves, edges, title), out / 'stribeck.png')
    return files


def write_cf(out, cases, results, args, figures):
    """Write and print the FMEP table against C_f and its plot."""
    rows = [tables.summary_row(r, oil=c.tags['oil'], boundary_friction_coefficient=c.tags['cf'])
            for c, r in zip(cases, results)]
    files = [out / 'cf.csv']
    tables.write_csv(files[0], tables.CF_COLUMNS, rows)
    print(tables.format_table(tables.CF_COLUMNS, rows))
    oils = list(dict.fromkeys(r['oil'] for r in rows))
    curves = [(oil, [r['boundary_friction_coefficient'] for r in rows if r['oil'] == oil],
               [r['fmep_pa'] for r in rows if r['oil'] == oil]) for oil in oils]
    title = case_title(cases[0].flat, oils, with_cf=False)
    files += figures.add(plots.cf_figure, (curves, title), out / 'cf.png')
    return files


def write_sensitivity(out, cases, results, args, figures):
    """Write and print the sensitivity table and its tornado plot."""
    return reports.write_sensitivity(out, cases, results)


def write_paper(out, cases, results, args, figures):
    """Write Table 3 side by side, the claims, and our version of each paper figure."""
    plain = [i for i, c in enumerate(cases) if 'cf' not in c.tags]
    base_cases = [cases[i] for i in plain]
    base_results = [results[i] for i in plain]
    files = write_oils(out, base_cases, base_results, args, figures)
    files += write_stribeck(out, base_cases, base_results, args, figures)
    files += reports.write_paper(out, cases, results, CF_KEY)
    return files


WRITERS = {'oils': write_oils, 'stribeck': write_stribeck, 'cf': write_cf,
           'sensitivity': write_sensitivity, 'paper': write_paper}


def run(args):
    """Run `skirt study STUDY`; return the exit code."""
    name = f'skirt study {args.study}'
    try:
        cases = plan_cases(args)
        if args.study in ('oils', 'paper'):
            parse_numbers(args.snapshot_deg, '--snapshot-deg', 0.0, 720.0, high_open=True)
        out = Path(args.out) / args.study
        out.mkdir(parents=True, exist_ok=True)
    except (ConfigError, ValueError, OSError) as err:
        print(f'{name}: {err}', file=sys.stderr)
        return 2
    cache = None if args.no_cache else ResultCache(args.cache_dir or Path(args.out) / 'cache')
    progress = CaseProgress(len(cases), args.study, enabled=not args.quiet)
    t0 = time.perf_counter()
    jobs = args.jobs or default_jobs()
    # One pool for the cases and then the figures (started only if either needs it).
    pool = StudyPool(jobs) if jobs > 1 and not args.scheduler else None
    try:
        try:
            # A sensitivity end may leave the physical range: a row marked not physical.
            results = run_cases(cases, jobs=jobs, scheduler=args.scheduler, cache=cache,
                                progress=progress, pool=pool,
                                keep_failed=args.study == 'sensitivity')
        except StudyError as err:
            print(f'{name}: {err}', file=sys.stderr)
            return 1
        except SchedulerError as err:
            print(f'{name}: {err}', file=sys.stderr)
            return 2
        t_cases = time.perf_counter() - t0
        figures = plots.FigureJobs()
        try:
            files = WRITERS[args.study](out, cases, results, args, figures)
        except StudyError as err:     # e.g. a sensitivity study whose defaults failed
            print(f'{name}: {err}', file=sys.stderr)
            return 1
        figures.run(pool)
    finally:
        if pool is not None:
            pool.close()
    cached = sum(r.from_cache for r in results)
    t_all = time.perf_counter() - t0
    print(f'cases: {len(results) - cached} computed, {cached} from the cache, {t_all:.1f} s '
          f'(cases {t_cases:.1f} s, tables and figures {t_all - t_cases:.1f} s)')
    for path in files:
        print(f'wrote {path}')
    return 0
