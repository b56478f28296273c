"""Disk cache of the FE compliance: a hit returns the stored matrix, a bad file is rebuilt."""

import numpy as np
import pytest

from skirt_ros.core.elastic import build_fe_compliance, fe_skirt
from skirt_ros.core.elastic.cache import cache_key, default_cache_dir, load_cached, store
from skirt_ros.core.geometry import SkirtGrid


@pytest.fixture
def counted_builds(monkeypatch):
    """Replace the FE build by a cheap SPD matrix that depends on E; count the calls."""
    calls = []

    def fake_build(grid, youngs_modulus_pa, *args, **kwargs):
        calls.append(youngs_modulus_pa)
        n = grid.theta_rad.size * grid.axial_position_m.size
        return (np.eye(n) + 0.1 * np.ones((n, n))) * (1.0 / youngs_modulus_pa)

    monkeypatch.setattr(fe_skirt, 'fe_compliance_matrix', fake_build)
    return calls


def grid():
    return SkirtGrid(4, 3, 0.0338, 37.5, 0.0415)


def test_second_build_is_read_from_the_cache(tmp_path, counted_builds):
    first = build_fe_compliance(grid(), 7e10, 0.33, 0.004, cache_dir=tmp_path)
    second = build_fe_compliance(grid(), 7e10, 0.33, 0.004, cache_dir=tmp_path)
    assert counted_builds == [7e10]
    assert np.array_equal(first.matrix, second.matrix)
    assert 'cached' in second.description
    # Another material is another key, hence another build and file.
    build_fe_compliance(grid(), 8e10, 0.33, 0.004, cache_dir=tmp_path)
    assert counted_builds == [7e10, 8e10]
    assert len(list(tmp_path.glob('compliance_*.npz'))) == 2


@pytest.mark.parametrize('damage', ['garbage', 'flipped_value', 'truncated'])
def test_corrupt_cache_file_is_rebuilt_not_trusted(tmp_path, counted_builds, damage):
    good = build_fe_compliance(grid(), 7e10, 0.33, 0.004, cache_dir=tmp_path).matrix
    (path,) = tmp_path.glob('compliance_*.npz')
    if damage == 'garbage':
        path.write_bytes(b'not an npz file at all')
    elif damage == 'truncated':
        path.write_bytes(path.read_bytes()[:200])
    else:
        with np.load(path) as data:
            parts = {k: data[k] for k in data.files}
        parts['matrix'] = parts['matrix'].copy()
        parts['matrix'][0, 0] *= 1.001  # silent corruption: only the checksum sees it
        np.savez(path, **parts)
    rebuilt = build_fe_compliance(grid(), 7e10, 0.33, 0.004, cache_dir=tmp_path).matrix
    assert len(counted_builds) == 2
    assert np.array_equal(rebuilt, good)
    # The rebuilt file was written back and is now a valid hit.
    n = good.shape[0]
    with np.load(path) as data:
        array, reason = load_cached(path, str(data['key']), (n, n))
    assert reason is None and np.array_equal(array, good)


def test_cache_reports_shape_and_key_mismatch(tmp_path):
    path = tmp_path / 'c.npz'
    store(path, 'abc', np.eye(3))
    assert load_cached(path, 'abc', (3, 3))[1] is None
    assert 'shape' in load_cached(path, 'abc', (4, 4))[1]
    assert 'another model' in load_cached(path, 'xyz', (3, 3))[1]


def test_cache_key_changes_with_any_parameter_and_ignores_order():
    base = {'a': 1.0, 'b': np.array([0.0, 1.0]), 'c': 'clamped'}
    assert cache_key(base) == cache_key(dict(reversed(list(base.items()))))
    assert cache_key(base) != cache_key({**base, 'a': 1.0 + 1e-15})
    assert cache_key(base) != cache_key({**base, 'b': np.array([0.0, 1.0 + 1e-15])})


def test_default_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    assert default_cache_dir() == tmp_path / 'skirt_ros'
