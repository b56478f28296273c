"""External compliance matrices: NPZ/CSV round trips, interpolation, refusal of bad files."""

import numpy as np
import pytest

from skirt_ros.core.elastic import (film_node_coordinates, load_compliance, MatrixImportError,
                                    save_csv, save_npz)
from skirt_ros.core.elastic.matrix_io import interpolation_matrix
from skirt_ros.core.geometry import SkirtGrid

RADIUS_M = 0.0415


def grid(n_axial=5, n_circ=4, angle_deg=37.5):
    return SkirtGrid(n_axial, n_circ, 0.0338, angle_deg, RADIUS_M)


def affine_rank_one(theta, y):
    """Return C = v v^T + c0 with v affine in (theta, y): linear interpolation reproduces it."""
    v = 1e-4 * (1.0 + 0.5 * theta + 20.0 * y)
    return np.outer(v, v) + 1e-9


def spd_matrix(n, seed=0):
    a = np.random.default_rng(seed).random((n, n))
    return 1e-8 * (a @ a.T / n + np.eye(n))


@pytest.mark.parametrize('save, suffix', [(save_npz, '.npz'), (save_csv, '.csv')])
def test_round_trip_on_the_same_grid_is_exact(tmp_path, save, suffix):
    g = grid()
    theta, y = film_node_coordinates(g)
    c = spd_matrix(theta.size)
    path = tmp_path / f'c{suffix}'
    save(path, c, theta, y)
    loaded = load_compliance(path, g)
    np.testing.assert_allclose(loaded.matrix, c, rtol=1e-15, atol=0)


def test_nodes_in_any_order_are_matched_to_ours(tmp_path):
    g = grid()
    theta, y = film_node_coordinates(g)
    c = spd_matrix(theta.size, seed=3)
    perm = np.random.default_rng(4).permutation(theta.size)
    save_npz(tmp_path / 'c.npz', c[np.ix_(perm, perm)], theta[perm], y[perm])
    np.testing.assert_allclose(load_compliance(tmp_path / 'c.npz', g).matrix, c, rtol=1e-14)


def test_a_finer_external_grid_is_interpolated_exactly_for_an_affine_kernel(tmp_path):
    fine, ours = grid(13, 9), grid(5, 4)
    theta, y = film_node_coordinates(fine)
    save_npz(tmp_path / 'fine.npz', affine_rank_one(theta, y), theta, y)
    loaded = load_compliance(tmp_path / 'fine.npz', ours)
    np.testing.assert_allclose(loaded.matrix, affine_rank_one(*film_node_coordinates(ours)),
                               rtol=1e-12)


def test_interpolation_rows_are_partitions_of_unity_and_stay_in_their_land():
    fine, ours = grid(9, 7), grid(6, 5)
    p = interpolation_matrix(*film_node_coordinates(fine), *film_node_coordinates(ours),
                             RADIUS_M).toarray()
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-14)
    assert p.min() >= 0.0
    their_theta = film_node_coordinates(fine)[0]
    our_theta = film_node_coordinates(ours)[0]
    crossing = (our_theta[:, None] < np.pi / 2) != (their_theta[None, :] < np.pi / 2)
    assert np.all(p[crossing] == 0.0)


def write_npz(path, theta, y, c):
    np.savez(path, theta_rad=theta, axial_position_m=y, compliance_m_per_n=c)
    return path


@pytest.mark.parametrize('change, message', [
    (lambda t, y, c: (t, y, c[:, :-1]), 'square'),
    (lambda t, y, c: (t[:-1], y, c), 'one per node'),
    (lambda t, y, c: (t, y, np.where(np.eye(len(t)) > 0, np.nan, c)), 'NaN'),
    (lambda t, y, c: (t, y, c + np.triu(c, 1) * 0.1), 'not symmetric'),
    (lambda t, y, c: (t, y, c - 2 * np.diag(np.diag(c)) * (np.arange(len(t)) == 3)),
     'diagonal must be positive'),
    (lambda t, y, c: (t, y, 10.0 * c * 1e3), 'mm/N'),  # our FE diagonal reaches 2e-7 m/N
    (lambda t, y, c: (t, y, c * 1e6), 'um/N'),
    (lambda t, y, c: (t, y, c * 1e-9), 'implausibly stiff'),
    (lambda t, y, c: (np.degrees(t), y, c), 'looks like degrees'),
    (lambda t, y, c: (np.where(np.arange(len(t)) == 1, t[0], t),
                      np.where(np.arange(len(t)) == 1, y[0], y), c), 'same'),
])
def test_bad_matrices_are_refused_naming_the_fault(tmp_path, change, message):
    g = grid()
    theta, y = film_node_coordinates(g)
    path = write_npz(tmp_path / 'bad.npz', *change(theta, y, spd_matrix(theta.size)))
    with pytest.raises(MatrixImportError, match=message):
        load_compliance(path, g)


def test_explicit_units_convert_a_matrix_in_mm_per_n(tmp_path):
    g = grid()
    theta, y = film_node_coordinates(g)
    c = spd_matrix(theta.size)
    write_npz(tmp_path / 'mm.npz', theta, y, c * 1e3)
    np.testing.assert_allclose(load_compliance(tmp_path / 'mm.npz', g, units='mm/N').matrix,
                               c, rtol=1e-14)


def test_an_external_grid_that_does_not_cover_our_lands_is_refused(tmp_path):
    narrow = grid(angle_deg=30.0)
    theta, y = film_node_coordinates(narrow)
    write_npz(tmp_path / 'narrow.npz', theta, y, spd_matrix(theta.size))
    with pytest.raises(MatrixImportError, match='do not cover our grid node'):
        load_compliance(tmp_path / 'narrow.npz', grid())


def test_missing_arrays_wrong_csv_layout_and_unknown_suffix_are_refused(tmp_path):
    np.savez(tmp_path / 'partial.npz', theta_rad=np.zeros(3))
    with pytest.raises(MatrixImportError, match='missing array.*axial_position_m'):
        load_compliance(tmp_path / 'partial.npz', grid())
    (tmp_path / 'bad.csv').write_text('# header\n0.0,0.0,1e-8\n0.1,0.0,1e-8\n')
    with pytest.raises(MatrixImportError, match='n rows of n \\+ 2 columns'):
        load_compliance(tmp_path / 'bad.csv', grid())
    (tmp_path / 'c.mat').write_text('')
    with pytest.raises(MatrixImportError, match='unknown format'):
        load_compliance(tmp_path / 'c.mat', grid())
