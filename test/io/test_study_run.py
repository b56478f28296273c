"""
skirt study end to end on a coarse grid: files, numbers equal to skirt sim, plots, cache.

One oils study runs once for the module (in this process, jobs = 1, so every solver
run is counted); the other tests read its output or rerun against its cache.
"""

import contextlib
import io
import json
import math
import os
import time
from xml.etree import ElementTree

from distributed import LocalCluster
import numpy as np
from PIL import Image
import pytest

from skirt_ros.cli.main import build_parser, main
from skirt_ros.cli.study import plan_cases
from skirt_ros.core.runner import LAST_CYCLE_KEYS
from skirt_ros.study import cases, execute, plots, stribeck
from skirt_ros.study.cache import ResultCache
from skirt_ros.study.labels import SCALES
from skirt_ros.study.progress import CaseProgress
from skirt_ros.study.tables import read_csv

COARSE = ['--set', 'grid.n_axial=8', '--set', 'grid.n_circumferential=5',
          '--set', 'solver.step_deg=20', '--cycles', '1']
OILS = ['SAE-20', 'SAE-50']
SUMMARY_KEYS = ('min_moft_m', 'max_hydrodynamic_pressure_pa', 'mean_power_loss_w', 'fmep_pa',
                'friction_work_j', 'max_contact_pressure_pa', 'periodic_residual')
CRANK_ANGLE_PNGS = {f'{stem}.png': names for stem, names in plots.CRANK_ANGLE_FIGURES.items()}
# The case every coarse figure names in its title.
CASE_TITLE = 'SAE-20, SAE-50 · 1000 rpm · C_f = 0.15 · grid 8 × 10 · elastic skirt, 16 load modes'


def skirt(*argv, calls=None):
    """Run `skirt ARGV` in this process; return (exit code, stdout, stderr, solver runs)."""
    calls = [] if calls is None else calls
    real = execute.run_cycles

    def counted(config, *args, **kwargs):
        calls.append(config.oil.name)
        return real(config, *args, **kwargs)

    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        mp.setattr(execute, 'run_cycles', counted)
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue(), calls


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    """Run the coarse oils study once; return its output directory and printout."""
    out = tmp_path_factory.mktemp('study')
    source = solver_source()
    rc, stdout, stderr, calls = skirt('study', 'oils', '--oils', ','.join(OILS), *COARSE,
                                      '--out', str(out), '--jobs', '1')
    assert rc == 0, stderr
    return {'out': out, 'stdout': stdout, 'stderr': stderr, 'calls': calls, 'source': source}


def solver_source():
    """Return the fingerprint of the solver's source files as they are now (not cached)."""
    return cases.code_fingerprint.__wrapped__()


@pytest.fixture(autouse=True)
def same_solver(request):
    """After each test on the study: it compared runs of one solver (others edit it)."""
    yield
    if 'study' in request.fixturenames:
        assert solver_source() == request.getfixturevalue('study')['source'], \
            'skirt_ros/core changed while these tests ran; the runs compared used other code'


def number(cell):
    """Return a CSV or JSON value as a float (null and '' are NaN)."""
    return math.nan if cell in (None, '') else float(cell)


def png_description(path):
    """
    Open a PNG (it must decode at 300 dpi) and return the figure description it carries.

    The SVG beside it must carry the same description.
    """
    with Image.open(path) as image:
        assert image.format == 'PNG' and image.size[0] > 1500 and image.size[1] > 1000
        assert [round(v) for v in image.info['dpi']] == [plots.DPI] * 2 == [300, 300]
        image.load()
        described = json.loads(image.text[plots.METADATA_KEY])
    root = ElementTree.parse(path.with_suffix('.svg')).getroot()
    text = root.find('.//{http://purl.org/dc/elements/1.1/}description')
    assert root.tag == '{http://www.w3.org/2000/svg}svg'
    assert json.loads(''.join(text.itertext())) == described
    return described


def unwrapped(label):
    """Join a long label drawn on two lines (broken before its unit) into one."""
    return label.replace('\n[', ' [')


def test_oils_study_writes_every_file_and_runs_each_oil_once(study):
    out = study['out']
    assert sorted(p.name for p in (out / 'oils').iterdir()) == sorted(
        ['oils.csv', 'oils_last_cycle.csv']
        + [f'{stem}.{ext}' for stem in ['snapshot_345deg', 'snapshot_560deg']
           + [n[:-4] for n in CRANK_ANGLE_PNGS] for ext in ('png', 'svg')])
    assert study['calls'] == OILS
    assert sorted(p.suffix for p in (out / 'cache').iterdir()) == ['.json'] * 2 + ['.npz'] * 2
    lines = study['stdout'].splitlines()
    assert lines[0].split()[:5] == ['oil', 'min_moft_m', 'max_hydrodynamic_pressure_pa',
                                    'mean_power_loss_w', 'fmep_pa']
    assert [line.split()[0] for line in lines[1:3]] == OILS
    assert 'cases: 2 computed, 0 from the cache' in study['stdout']
    # The progress bar (stderr is not a terminal here: one line per finished case).
    assert 'oils [' in study['stderr'] and '2/2 cases' in study['stderr']


def test_table_equals_skirt_sim_for_the_same_case(study, tmp_path):
    oil = OILS[1]  # the second row: the table is not just the first run's numbers
    path = tmp_path / 'sim.json'
    rc, _, err, _ = skirt('sim', *COARSE, '--oil', oil, '--json', str(path), '--quiet')
    assert rc == 0, err
    sim = json.loads(path.read_text())
    row = {r['oil']: r for r in read_csv(study['out'] / 'oils' / 'oils.csv')}[oil]
    last = sim['cycles'][-1]
    assert int(row['cycles_run']) == len(sim['cycles']) == 1
    assert row['converged'] == ('true' if sim['converged'] else 'false')
    for key in SUMMARY_KEYS:
        np.testing.assert_array_equal(number(row[key]), number(last[key]), err_msg=key)
    steps = [r for r in read_csv(study['out'] / 'oils' / 'oils_last_cycle.csv')
             if r['oil'] == oil]
    assert len(steps) == 36
    for key in LAST_CYCLE_KEYS:
        np.testing.assert_array_equal([number(r[key]) for r in steps],
                                      [number(v) for v in sim['last_cycle'][key]], err_msg=key)


def test_crank_angle_plots_have_their_labels_and_one_line_per_oil(study):
    steps = read_csv(study['out'] / 'oils' / 'oils_last_cycle.csv')
    for name, series in CRANK_ANGLE_PNGS.items():
        described = png_description(study['out'] / 'oils' / name)
        axes = described['axes']
        assert [unwrapped(a['ylabel']) for a in axes] == [plots.LABELS[s] for s in series], name
        assert axes[-1]['xlabel'] == 'crank angle [deg]'
        assert described['suptitle'] == 'last cycle: ' + CASE_TITLE
        # One legend, outside the axes (none of them holds one).
        assert described['legends'] == [OILS]
        assert not any(ax['legend_inside'] for ax in axes)
        for ax, key in zip(axes, series):
            assert ax['lines'] == OILS, name
            # What was drawn is the last cycle of the table, oil by oil, in plot units.
            for oil, data in zip(OILS, ax['line_data']):
                values = [SCALES[key] * number(r[key]) for r in steps if r['oil'] == oil]
                assert data == {'n': 36, 'x': [0.0, 700.0],
                                'y': [min(values), max(values)]}, (name, oil)
    moft = png_description(study['out'] / 'oils' / 'moft.png')['axes'][0]
    assert moft['ylabel'] == 'minimum oil film thickness [µm]'


def test_snapshots_show_both_fields_of_every_oil_at_the_nearest_step(study):
    cache = study['out'] / 'cache'
    fields = {}
    for entry in cache.glob('*.json'):
        doc = json.loads(entry.read_text())
        with np.load(entry.with_suffix('.npz')) as data:
            fields[doc['label']] = {k: data[k] for k in data.files}
    for target, step in ((345, 340.0), (560, 560.0)):
        described = png_description(study['out'] / 'oils' / f'snapshot_{target}deg.png')
        assert described['suptitle'].startswith(f'film at {target} deg crank angle')
        assert described['suptitle'].endswith('\n' + CASE_TITLE)
        assert ('nearest step: 340 deg' in described['suptitle']) == (target == 345)
        panels = {a['title']: a for a in described['axes'] if a['title']}
        assert sorted(panels) == sorted(f'{oil}: {plots.SNAPSHOT_TITLES[name]}' for oil in OILS
                                        for name in ('film_thickness_m', 'fill_fraction'))
        k = int(step // 20)
        for oil in OILS:
            for name in ('film_thickness_m', 'fill_fraction'):
                panel = panels[f'{oil}: {plots.SNAPSHOT_TITLES[name]}']
                assert unwrapped(panel['xlabel']) in ('', plots.LABELS['theta_rad'])
                field = SCALES[name] * fields[oil][name][k]
                lands = field[:, :5], field[:, 5:]
                assert panel['meshes'] == [[float(v.min()), float(v.max())] for v in lands]
        colourbars = [a['ylabel'] for a in described['axes'] if not a['title']]
        assert colourbars == [plots.LABELS['film_thickness_m'], plots.LABELS['fill_fraction']]


def test_stribeck_study_reuses_the_cache_and_marks_regimes(study):
    rc, stdout, err, calls = skirt('study', 'stribeck', '--oils',
                                   ','.join(OILS), *COARSE, '--out', str(study['out']),
                                   '--jobs', '1')
    assert rc == 0, err
    assert calls == [] and 'cases: 0 computed, 2 from the cache' in stdout
    folder = study['out'] / 'stribeck'
    assert sorted(p.name for p in folder.iterdir()) == [
        'stribeck.csv', 'stribeck.png', 'stribeck.svg', 'stribeck_bands.csv']
    points = read_csv(folder / 'stribeck.csv')
    steps = read_csv(study['out'] / 'oils' / 'oils_last_cycle.csv')
    for oil in OILS:
        mine = [r for r in steps if r['oil'] == oil]
        keep = stribeck.plottable([number(r['stribeck_number']) for r in mine],
                                  [number(r['friction_coefficient']) for r in mine])
        drawn = [r for r in points if r['oil'] == oil]
        assert [number(r['friction_coefficient']) for r in drawn] == \
            [number(r['friction_coefficient']) for r, k in zip(mine, keep) if k]
        assert 30 <= len(drawn) <= 36
    assert {r['regime'] for r in points} <= set(stribeck.REGIMES)
    described = png_description(folder / 'stribeck.png')
    ax = described['axes'][0]
    assert ax['xscale'] == 'log' and ax['lines'] == OILS
    assert ax['xlabel'] == 'Stribeck number μ|U|/(wL) [–]'
    assert ax['ylabel'] == 'effective friction coefficient |F_f|/W [–]'
    assert described['suptitle'].endswith('\n' + CASE_TITLE)
    assert described['legends'] == [OILS] and not ax['legend_inside']
    bands = read_csv(folder / 'stribeck_bands.csv')
    assert ax['texts'] == [b['regime'] for b in bands] and bands
    # The bands tile the axis, and the printed count of steps outside their own band
    # is the count in the table.
    assert number(bands[0]['stribeck_from']) == 0.0 and bands[-1]['stribeck_to'] == 'inf'
    assert all(a['stribeck_to'] == b['stribeck_from'] for a, b in zip(bands, bands[1:]))
    wrong = sum(not number(b['stribeck_from']) <= number(r['stribeck_number'])
                < number(b['stribeck_to'])
                for r in points for b in bands if b['regime'] == r['regime'])
    wrong += sum(r['regime'] not in {b['regime'] for b in bands} for r in points)
    assert f'steps outside the band of their regime: {wrong}' in stdout


def test_a_damaged_cache_entry_is_recomputed_to_the_same_numbers(study):
    argv = ['study', 'stribeck', '--oils', ','.join(OILS), *COARSE, '--out',
            str(study['out']), '--jobs', '1']
    rc, stdout, _, calls = skirt(*argv)
    assert rc == 0 and calls == [] and 'cases: 0 computed, 2 from the cache' in stdout
    points = (study['out'] / 'stribeck' / 'stribeck.csv').read_bytes()
    # Truncate the SAE-50 entry: only SAE-50 runs again, and gives the same numbers.
    for entry in (study['out'] / 'cache').glob('*.json'):
        if json.loads(entry.read_text())['label'] == 'SAE-50':
            entry.write_text(entry.read_text()[:100])
    rc, stdout, stderr, calls = skirt(*argv)
    assert rc == 0 and calls == ['SAE-50'] and 'unreadable' in stderr
    assert 'cases: 1 computed, 1 from the cache' in stdout
    assert (study['out'] / 'stribeck' / 'stribeck.csv').read_bytes() == points
    rc, stdout, _, calls = skirt(*argv)
    assert calls == [] and 'cases: 0 computed, 2 from the cache' in stdout


def test_cf_study_tables_fmep_per_coefficient_and_shares_the_cache(study):
    rc, stdout, err, calls = skirt('study', 'cf', '--oils', 'SAE-20', '--cf-values',
                                   '0.05,0.15', *COARSE, '--out', str(study['out']),
                                   '--jobs', '1')
    assert rc == 0, err
    # C_f = 0.15 is the default: the oils study already ran that case.
    assert calls == ['SAE-20'] and 'cases: 1 computed, 1 from the cache' in stdout
    rows = read_csv(study['out'] / 'cf' / 'cf.csv')
    assert [(r['oil'], number(r['boundary_friction_coefficient'])) for r in rows] == \
        [('SAE-20', 0.05), ('SAE-20', 0.15)]
    oils_row = {r['oil']: r for r in read_csv(study['out'] / 'oils' / 'oils.csv')}['SAE-20']
    assert rows[1]['fmep_pa'] == oils_row['fmep_pa']
    assert rows[0]['fmep_pa'] != rows[1]['fmep_pa']
    described = png_description(study['out'] / 'cf' / 'cf.png')
    ax = described['axes'][0]
    assert ax['lines'] == ['SAE-20']
    assert ax['xlabel'] == 'boundary friction coefficient C_f [–]'
    assert ax['ylabel'] == 'friction mean effective pressure [kPa]'
    assert described['suptitle'] == ('skirt FMEP against the boundary friction coefficient '
                                     'C_f\nSAE-20 · 1000 rpm · grid 8 × 10 · elastic skirt, '
                                     '16 load modes')
    fmep = [1e-3 * number(r['fmep_pa']) for r in rows]
    assert ax['line_data'] == [{'n': 2, 'x': [0.05, 0.15], 'y': [min(fmep), max(fmep)]}]


def test_process_pool_and_dask_give_the_numbers_of_the_serial_run(study, tmp_path):
    # The cf study at the default C_f = 0.15 runs the oils study's cases again (no cache).
    serial = {r['oil']: r for r in read_csv(study['out'] / 'oils' / 'oils.csv')}
    common = ['study', 'cf', '--cf-values', '0.15', *COARSE, '--no-cache']
    rc, _, err, _ = skirt(*common, '--oils', ','.join(OILS), '--out', str(tmp_path / 'pool'),
                          '--jobs', '2')
    assert rc == 0, err
    # Threads, not processes: the cluster starts in 0.1 s; tcp on loopback still
    # serialises every case and every result.
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol='tcp://',
                      host='127.0.0.1', dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        rc, _, err, _ = skirt(*common, '--oils', OILS[1], '--out', str(tmp_path / 'dask'),
                              '--scheduler', cluster.scheduler_address)
    assert rc == 0, err
    for backend, oils in (('pool', OILS), ('dask', OILS[1:])):
        rows = read_csv(tmp_path / backend / 'cf' / 'cf.csv')
        assert [r['oil'] for r in rows] == oils
        for row in rows:
            for key in ('fmep_pa', 'mean_power_loss_w', 'friction_work_j', 'min_moft_m',
                        'max_contact_pressure_pa', 'cycles_run', 'converged'):
                assert row[key] == serial[row['oil']][key], (backend, key)


def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(execute.SchedulerError, match='--scheduler tcp://127.0.0.1:9: cannot '
                       'connect to a Dask scheduler'):
        execute.connect('tcp://127.0.0.1:9', timeout_s=0.5)


def pool_workers():
    """Return the live grandchildren of this process: the workers under the forkserver."""
    parents = {}
    for entry in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{entry}/stat') as handle:
                state, ppid = handle.read().rsplit(')', 1)[1].split()[:2]
        except (OSError, ValueError):
            continue
        if state != 'Z':
            parents[int(entry)] = int(ppid)
    children = {pid for pid, ppid in parents.items() if ppid == os.getpid()}
    return {pid for pid, ppid in parents.items() if ppid in children}


class InterruptOnceRunning(CaseProgress):
    """A progress bar that raises KeyboardInterrupt (a Ctrl-C) once the workers run."""

    def refresh(self):
        if pool_workers():
            raise KeyboardInterrupt


def test_interrupting_a_pool_run_ends_its_workers(tmp_path):
    # Default grid and step: one cycle takes several seconds, much longer than this test.
    argv = ['study', 'cf', '--oils', 'SAE-20', '--cf-values', '0.05,0.1,0.2', '--cycles', '1']
    todo = plan_cases(build_parser().parse_args(argv))
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        execute.run_cases(todo, jobs=2, cache=ResultCache(tmp_path),
                          progress=InterruptOnceRunning(len(todo), 'cf', enabled=False))
    deadline = time.perf_counter() + 5.0
    while pool_workers() and time.perf_counter() < deadline:
        time.sleep(0.05)
    assert not pool_workers()
    assert time.perf_counter() - t0 < 10.0 and not list(tmp_path.iterdir())
