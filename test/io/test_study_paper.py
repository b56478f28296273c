"""
skirt study paper and sensitivity end to end on a coarse grid: files and their numbers.

The paper study's Table 3 must hold the oils table's numbers and the paper's, with
the relative error recomputed here; the sensitivity study's changes must be the
ratios of its own figures to those of the defaults, which are the paper study's.
"""

import math

import pytest

from skirt_ros.cli.main import main
from skirt_ros.study.table3 import FIGURES
from skirt_ros.study.table3 import PAPER_TABLE3
from skirt_ros.study.tables import read_csv

COARSE = ['--set', 'grid.n_axial=8', '--set', 'grid.n_circumferential=5',
          '--set', 'solver.step_deg=20', '--cycles', '1', '--jobs', '1', '--quiet']


@pytest.fixture(scope='module')
def out(tmp_path_factory):
    """Run the coarse paper study once; return its output directory."""
    path = tmp_path_factory.mktemp('paper')
    assert main(['study', 'paper', '--cf-values', '0.05', '--out', str(path)] + COARSE) == 0
    return path


def test_paper_study_tables_ours_beside_table_3(out):
    oils = {r['oil']: r for r in read_csv(out / 'paper' / 'oils.csv')}
    rows = read_csv(out / 'paper' / 'table3.csv')
    expected = [(oil, name) for oil in PAPER_TABLE3 for name in FIGURES]
    assert [(r['oil'], r['figure']) for r in rows] == expected
    for r in rows:
        ours, paper = float(r['ours']), float(r['paper'])
        assert ours == float(oils[r['oil']][r['figure']])
        assert paper == PAPER_TABLE3[r['oil']][r['figure']]
        assert float(r['relative_error']) == pytest.approx((ours - paper) / paper, rel=1e-12)
        assert r['within_goal'] == ('true' if abs(ours - paper) <= 0.25 * paper else 'false')
    # 3 trends, the expansion peak, 3 changes SAE-50 to SAE-20, contact per oil (3),
    # the viscosity ratio, 2 cavitation sides, cavitation against viscosity, periodicity
    claims = read_csv(out / 'paper' / 'claims.csv')
    assert len(claims) == 15 and {c['holds'] for c in claims} <= {'true', 'false'}
    for stem in ('cf_friction_force', 'fill_sae20_sae30_345deg', 'fill_sae20_sae30_560deg',
                 'cylinder_pressure', 'moft', 'stribeck'):
        assert (out / 'paper' / f'{stem}.png').stat().st_size > 10_000
        assert (out / 'paper' / f'{stem}.svg').stat().st_size > 10_000


def test_paper_study_refuses_other_oils(capsys):
    assert main(['study', 'paper', '--oils', 'SAE-20,SAE-30'] + COARSE) == 2
    assert "the paper study runs the paper's oils, SAE-20,SAE-30,SAE-50" in \
        capsys.readouterr().err


def test_sensitivity_changes_are_relative_to_the_defaults(out):
    # The defaults are the paper study's cases: they come from its cache.
    assert main(['study', 'sensitivity', '--inputs', 'rotary_inertia', '--out', str(out)]
                + COARSE) == 0
    rows = read_csv(out / 'sensitivity' / 'sensitivity.csv')
    base = {r['oil']: r for r in rows if r['input'] == 'defaults'}
    oils = {r['oil']: r for r in read_csv(out / 'paper' / 'oils.csv')}
    assert sorted(base) == sorted(oils)
    ends = [r for r in rows if r['input'] != 'defaults']
    expected = [(end, oil) for end in ('low', 'high') for oil in PAPER_TABLE3]
    assert [(r['end'], r['oil']) for r in ends] == expected
    for r in ends:
        assert r['physical'] == 'true'
        for name in FIGURES:
            assert float(base[r['oil']][name]) == float(oils[r['oil']][name])
            change = float(r[name]) / float(base[r['oil']][name]) - 1.0
            assert math.isclose(float(r[f'change_{name}']), change, rel_tol=1e-9,
                                abs_tol=1e-12)
    assert (out / 'sensitivity' / 'tornado.png').exists()
    assert main(['study', 'sensitivity', '--inputs', 'nonsense'] + COARSE) == 2


def test_a_sensitivity_end_whose_solver_fails_is_a_row_not_physical(out, capsys):
    # On this coarse grid the 18.75 deg lands run every oil's skirt into the liner: the
    # stepper fails those runs. The study must still write its table, with those rows
    # marked not physical, and name each failure; the other end stays physical.
    capsys.readouterr()
    assert main(['study', 'sensitivity', '--inputs', 'skirt_angle', '--out', str(out)]
                + COARSE) == 0
    err = capsys.readouterr().err
    rows = [r for r in read_csv(out / 'sensitivity' / 'sensitivity.csv')
            if r['input'] != 'defaults']
    assert {(r['end'], r['physical']) for r in rows} == {('low', 'false'), ('high', 'true')}
    for oil in PAPER_TABLE3:
        assert f'{oil} skirt_angle low: solver failed: ' in err
    assert err.count('(kept, not physical)') == len(PAPER_TABLE3)


def test_every_tornado_bar_sits_beside_the_label_of_its_own_input(out):
    # The three axes of an oil share their y labels, so all three must draw their bars
    # in one order: each bar's length must be its labelled input's change.
    from skirt_ros.study.plots import tornado_figure
    from skirt_ros.study.sensitivity import OPEN_INPUTS
    assert main(['study', 'sensitivity', '--inputs', 'profile_rise,liner_bdc,wall_thickness',
                 '--out', str(out)] + COARSE) == 0
    rows = [dict(r, physical=r['physical'] == 'true',
                 **{f'change_{n}': float(r[f'change_{n}']) for n in FIGURES})
            for r in read_csv(out / 'sensitivity' / 'sensitivity.csv') if r['input'] != 'defaults']
    names = {r['input'] for r in rows}
    inputs = [item for item in OPEN_INPUTS if item.name in names]
    oils = list(PAPER_TABLE3)
    fig = tornado_figure(rows, oils, inputs)
    fig.canvas.draw()       # the tick labels exist once drawn
    axes = fig.axes[:len(oils) * len(FIGURES)]
    by_key = {(r['input'], r['end'], r['oil']): r for r in rows}
    checked = 0
    for index, ax in enumerate(axes):
        oil, name = oils[index // len(FIGURES)], FIGURES[index % len(FIGURES)]
        # the labels are drawn on the row's first axes only (sharey)
        labels = [t.get_text() for t in axes[index - index % len(FIGURES)].get_yticklabels()]
        for bar in ax.patches:
            y = bar.get_y() + bar.get_height() / 2
            k = round(y)
            end = 'low' if y < k else 'high'
            want = 100.0 * by_key[(labels[k], end, oil)][f'change_{name}']
            assert bar.get_width() == pytest.approx(want, rel=1e-12, abs=1e-12), \
                (oil, name, labels[k], end)
            checked += 1
    assert checked == len(oils) * len(FIGURES) * len(inputs) * 2
