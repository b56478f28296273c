"""Compliance operators: the rigid, dense and low-rank h_e = C F share one interface."""

import numpy as np
import pytest

from skirt_ros.core.elastic import DenseCompliance, LowRankCompliance, RigidCompliance
from skirt_ros.core.elastic.operators import TooFewLoadPatterns


def smooth_spd_kernel(n_axial=6, n_theta=8):
    """Return an SPD matrix with decaying spectrum: a Gaussian kernel over a node grid."""
    y, th = np.meshgrid(np.linspace(0.0, 0.03, n_axial), np.linspace(0.0, 0.6, n_theta),
                        indexing='ij')
    x = np.column_stack([y.ravel(), 0.04 * th.ravel()])
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=2)
    return 1e-8 * np.exp(-d2 / (2 * 0.01 ** 2)) + 1e-12 * np.eye(x.shape[0])


def test_rigid_gives_zero_deformation_of_the_force_shape():
    f = np.arange(12.0).reshape(3, 4)
    h = RigidCompliance().deformation_m(f)
    assert h.shape == (3, 4)
    assert np.all(h == 0.0)


def test_dense_is_the_matrix_product_in_row_major_node_order():
    rng = np.random.default_rng(1)
    c = rng.random((6, 6))
    c = c @ c.T
    f = rng.random((2, 3))
    h = DenseCompliance(c).deformation_m(f)
    assert h.shape == (2, 3)
    np.testing.assert_allclose(h.ravel(), c @ f.ravel(), rtol=1e-14)
    # Node (row 1, column 2) is index 1 * 3 + 2 = 5: its unit force gives column 5.
    e = np.zeros((2, 3))
    e[1, 2] = 1.0
    np.testing.assert_allclose(DenseCompliance(c).deformation_m(e).ravel(), c[:, 5])


def test_dense_refuses_a_force_of_the_wrong_size_or_non_finite():
    op = DenseCompliance(np.eye(4))
    with pytest.raises(ValueError, match='has 6 values'):
        op.deformation_m(np.ones((2, 3)))
    with pytest.raises(ValueError, match='NaN'):
        op.deformation_m(np.array([1.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match='square'):
        DenseCompliance(np.ones((3, 4)))


@pytest.mark.parametrize('rel_error', [1e-2, 1e-3, 1e-5])
def test_low_rank_honours_its_error_bound_with_the_smallest_rank(rel_error):
    c = smooth_spd_kernel()
    op = LowRankCompliance.from_dense(c, rel_error=rel_error)
    err = np.linalg.norm(c - op.matrix, 2) / np.linalg.norm(c, 2)
    assert err <= rel_error
    np.testing.assert_allclose(err, op.relative_error, rtol=1e-6)
    assert op.rank < c.shape[0]
    # One rank fewer would break the bound: the rank is the smallest that keeps it.
    smaller = LowRankCompliance.from_dense(c, rank=op.rank - 1)
    assert np.linalg.norm(c - smaller.matrix, 2) / np.linalg.norm(c, 2) > rel_error
    f = np.random.default_rng(2).standard_normal(c.shape[0])
    np.testing.assert_allclose(op.deformation_m(f), op.matrix @ f, rtol=1e-10, atol=1e-22)
    assert np.linalg.norm(op.deformation_m(f) - c @ f) <= rel_error * np.linalg.norm(
        c, 2) * np.linalg.norm(f) * (1 + 1e-9)


def test_low_rank_at_full_rank_reproduces_the_matrix():
    c = smooth_spd_kernel(3, 4)
    op = LowRankCompliance.from_dense(DenseCompliance(c), rank=c.shape[0])
    assert op.relative_error == 0.0
    np.testing.assert_allclose(op.matrix, c, rtol=0, atol=1e-12 * np.abs(c).max())


def test_low_rank_refuses_bad_matrices_and_arguments():
    c = smooth_spd_kernel(3, 4)
    with pytest.raises(ValueError, match='exactly one'):
        LowRankCompliance.from_dense(c)
    with pytest.raises(ValueError, match='not symmetric'):
        LowRankCompliance.from_dense(c + np.triu(c, 1) * 1e-3, rel_error=1e-3)
    with pytest.raises(ValueError, match='positive semi-definite'):
        LowRankCompliance.from_dense(c - 2e-8 * np.eye(c.shape[0]), rel_error=1e-3)
    with pytest.raises(ValueError, match=r'rank = 0'):
        LowRankCompliance.from_dense(c, rank=0)


def test_load_basis_is_exact_on_its_loads_and_never_overstates_a_deformation():
    c = smooth_spd_kernel()
    rng = np.random.default_rng(3)
    patterns = rng.standard_normal((3, c.shape[0]))
    # Ten loads that are combinations of three patterns: rank 3 spans them all.
    loads = rng.standard_normal((10, 3)) @ patterns
    op = LowRankCompliance.from_loads(c, loads, rank=3)
    assert op.rank == 3
    assert op.load_energy_error < 1e-6
    for f in loads:
        np.testing.assert_allclose(op.deformation_m(f), c @ f, rtol=0,
                                   atol=1e-9 * np.abs(c @ f).max())
    # C - C_W is positive semi-definite (the Galerkin compliance is a Schur complement).
    gap = np.linalg.eigvalsh(c - op.matrix)
    assert gap.min() >= -1e-12 * np.abs(c).max()
    # Off its loads the bound sqrt(|C|_2 F^T (C - C_W) F) holds.
    f = rng.standard_normal(c.shape[0])
    error = np.linalg.norm(c @ f - op.deformation_m(f))
    bound = op.error_bound_m(c, f)
    assert error <= bound * (1 + 1e-9)
    assert error > 0.0


def test_load_basis_refuses_a_rank_its_loads_do_not_span():
    c = smooth_spd_kernel(3, 4)
    loads = np.outer([1.0, 2.0, -1.0], np.arange(c.shape[0], dtype=float))
    # three loads of one pattern
    with pytest.raises(TooFewLoadPatterns, match='span only 1 independent') as refused:
        LowRankCompliance.from_loads(c, loads, rank=2)
    assert refused.value.independent == 1
    with pytest.raises(ValueError, match=r'rank = 4'):
        LowRankCompliance.from_loads(c, loads, rank=4)
