"""The study's result cache: exact round trip, and damaged entries count as missing."""

import io

import numpy as np
import pytest

from skirt_ros.core.results import CYCLE_SCALAR_NAMES
from skirt_ros.study import execute
from skirt_ros.study.cache import ResultCache
from skirt_ros.study.cases import Case
from skirt_ros.study.execute import CaseResult, SERIES_NAMES


def make_case(keep_fields=True, rpm=1000.0):
    return Case(label='SAE-30', flat={'oil.name': 'SAE-30', 'engine.speed_rpm': rpm},
                oils={}, pressure={'kind': 'model'}, cycles=1, until_periodic=False,
                keep_fields=keep_fields)


def make_result(case, with_fields=True, n_steps=4):
    rng = np.random.default_rng(7)
    summary = {name: float(rng.normal()) for name in CYCLE_SCALAR_NAMES}
    summary.update(cycle=0, periodic=False, periodic_residual=float('nan'))
    series = {name: rng.normal(size=n_steps) for name in SERIES_NAMES}
    series['stribeck_number'][0] = np.inf  # unloaded step
    fields = None
    if with_fields:
        fields = {'film_thickness_m': rng.random((n_steps, 3, 4)),
                  'fill_fraction': rng.random((n_steps, 3, 4)),
                  'axial_position_m': np.linspace(0, 1, 3), 'theta_rad': np.arange(4.0)}
    return CaseResult(key=case.key(), label=case.label, converged=False, cycles=[summary],
                      series=series, fields=fields, wall_s=1.5)


def assert_same(a, b):
    assert (a.key, a.converged, a.wall_s) == (b.key, b.converged, b.wall_s)
    np.testing.assert_equal(a.cycles, b.cycles)
    assert sorted(a.series) == sorted(b.series)
    for name in a.series:
        np.testing.assert_array_equal(a.series[name], b.series[name])
    if a.fields is None or b.fields is None:
        assert a.fields is None and b.fields is None
        return
    for name in a.fields:
        np.testing.assert_array_equal(a.fields[name], b.fields[name])


def test_round_trip_is_exact(tmp_path):
    cache, case = ResultCache(tmp_path), make_case()
    assert cache.load(case) is None
    result = make_result(case)
    cache.store(case, result)
    loaded = cache.load(case)
    assert loaded.from_cache and not result.from_cache
    assert_same(loaded, result)
    assert np.isinf(loaded.series['stribeck_number'][0])
    assert np.isnan(loaded.summary['periodic_residual'])
    # Another input is another entry.
    assert cache.load(make_case(rpm=1001.0)) is None


def test_an_entry_without_fields_serves_only_cases_that_need_none(tmp_path):
    cache = ResultCache(tmp_path)
    lean = make_case(keep_fields=False)
    cache.store(lean, make_result(lean, with_fields=False))
    assert cache.load(lean).fields is None
    assert cache.load(make_case(keep_fields=True)) is None
    full = make_case(keep_fields=True)
    cache.store(full, make_result(full))
    assert cache.load(lean) is not None and cache.load(full).fields is not None


def damage(path, how):
    if how == 'truncated':
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif how == 'empty':
        path.write_bytes(b'')
    elif how == 'garbage':
        path.write_bytes(b'\x00\xff not a cache entry')


def test_damaged_entries_are_recomputed_not_trusted(tmp_path):
    for target in ('json', 'npz'):
        for how in ('truncated', 'empty', 'garbage'):
            log = io.StringIO()
            cache, case = ResultCache(tmp_path / f'{target}-{how}', log=log), make_case()
            cache.store(case, make_result(case))
            json_path, npz_path = cache.paths(case.key())
            damage(json_path if target == 'json' else npz_path, how)
            assert cache.load(case) is None, (target, how)
            assert 'unreadable' in log.getvalue() and 'recomputing' in log.getvalue()
            # Storing the recomputed result repairs the entry.
            cache.store(case, make_result(case))
            assert_same(cache.load(case), make_result(case))


def test_an_entry_of_another_key_or_format_is_refused(tmp_path):
    log = io.StringIO()
    cache, case = ResultCache(tmp_path, log=log), make_case()
    cache.store(case, make_result(case))
    json_path = cache.paths(case.key())[0]
    text = json_path.read_text()
    json_path.write_text(text.replace('"format": 1', '"format": 0'))
    assert cache.load(case) is None
    json_path.write_text(text.replace(case.key(), '0' * 64))
    assert cache.load(case) is None
    json_path.write_text(text.replace('"moft_m": [', '"moft_m": [1.0, '))
    assert cache.load(case) is None
    assert log.getvalue().count('unreadable') == 3


def test_no_temporary_files_are_left_behind(tmp_path):
    cache, case = ResultCache(tmp_path), make_case()
    cache.store(case, make_result(case))
    assert sorted(p.suffix for p in tmp_path.iterdir()) == ['.json', '.npz']


def test_cases_failing_alike_are_reported_once_with_their_labels(monkeypatch):
    """A bad value shared by every case is named once, as `skirt sim` names it."""
    from skirt_ros.core.config import ConfigError
    cases = [make_case(rpm=rpm) for rpm in (1000.0, 2000.0, 3000.0)]
    for case, label in zip(cases, ('a', 'b', 'c')):
        case.label = label

    def fake_run(case):
        if case.label == 'b':
            raise ValueError('diverged')
        raise ConfigError('elastic.load_modes = 500: must be in [0, 365] for this design')

    monkeypatch.setattr(execute, 'run_case', fake_run)
    with pytest.raises(execute.StudyError) as err:
        execute.run_cases(cases, jobs=1)
    assert str(err.value) == ('3 of 3 cases failed: a, c: elastic.load_modes = 500: must be '
                              'in [0, 365] for this design; b: ValueError: diverged')


def test_run_cases_caches_each_result_and_reports_failed_cases(tmp_path, monkeypatch):
    good, bad = make_case(), make_case(rpm=2000.0)
    bad.label = 'SAE-30 fast'

    def fake_run(case):
        if case is bad:
            raise ValueError('diverged')
        return make_result(case)

    monkeypatch.setattr(execute, 'run_case', fake_run)
    cache = ResultCache(tmp_path)
    with pytest.raises(execute.StudyError,
                       match='1 of 2 cases failed: SAE-30 fast: ValueError: diverged'):
        execute.run_cases([bad, good], jobs=1, cache=cache)
    assert cache.load(bad) is None
    assert_same(cache.load(good), make_result(good))
    # The next run computes only what failed.
    calls = []
    monkeypatch.setattr(execute, 'run_case', lambda case: calls.append(case) or
                        make_result(case))
    results = execute.run_cases([bad, good], jobs=1, cache=cache)
    assert calls == [bad] and [r.from_cache for r in results] == [False, True]


def test_a_result_of_another_solver_is_used_but_not_cached(tmp_path, monkeypatch, capsys):
    case = make_case()
    foreign = make_result(case)
    foreign.key = 'f' * 64  # what a worker with other solver sources computes
    monkeypatch.setattr(execute, 'run_case', lambda c: foreign)
    assert execute.run_cases([case], jobs=1, cache=ResultCache(tmp_path)) == [foreign]
    assert not list(tmp_path.iterdir())
    assert 'the worker ran another solver version' in capsys.readouterr().err
