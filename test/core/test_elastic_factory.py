"""make_compliance: the elastic.* keys pick the rigid, imported, FE and low-rank operators."""

import numpy as np
import pytest

from skirt_ros.core.elastic import (DenseCompliance, fe_skirt, film_node_coordinates,
                                    LowRankCompliance, make_compliance, RigidCompliance,
                                    save_npz)
from skirt_ros.core.geometry import SkirtGrid


def grid():
    return SkirtGrid(4, 3, 0.0338, 37.5, 0.0415)


def spd(n):
    a = np.random.default_rng(5).random((n, n))
    return 1e-8 * (a @ a.T / n + np.eye(n))


def test_disabled_is_rigid():
    assert isinstance(make_compliance(grid(), enabled=False), RigidCompliance)


def test_matrix_path_imports_and_rank_truncates(tmp_path):
    g = grid()
    theta, y = film_node_coordinates(g)
    c = spd(theta.size)
    save_npz(tmp_path / 'c.npz', c, theta, y)
    dense = make_compliance(g, enabled=True, matrix_path=str(tmp_path / 'c.npz'))
    assert isinstance(dense, DenseCompliance)
    np.testing.assert_allclose(dense.matrix, c, rtol=1e-15)
    low = make_compliance(g, enabled=True, matrix_path=str(tmp_path / 'c.npz'), rank=3)
    assert isinstance(low, LowRankCompliance) and low.rank == 3
    top3 = np.linalg.eigvalsh(c)[::-1][:3]
    np.testing.assert_allclose(low.eigenvalues_m_per_n, top3, rtol=1e-12)
    with pytest.raises(ValueError, match='elastic.rank = -1'):
        make_compliance(g, enabled=True, matrix_path=str(tmp_path / 'c.npz'), rank=-1)


def test_without_matrix_path_the_fe_model_is_built_with_the_config_material(tmp_path,
                                                                            monkeypatch):
    seen = {}

    def fake_build(grid, youngs_modulus_pa, poisson_ratio, wall_thickness_m,
                   pin_to_skirt_top_m, **kwargs):
        seen.update(E=youngs_modulus_pa, nu=poisson_ratio, t=wall_thickness_m,
                    a=pin_to_skirt_top_m)
        n = grid.theta_rad.size * grid.n_axial
        return spd(n)

    monkeypatch.setattr(fe_skirt, 'fe_compliance_matrix', fake_build)
    op = make_compliance(grid(), enabled=True, youngs_modulus_pa=8e10, poisson_ratio=0.3,
                         wall_thickness_m=0.003, cache_dir=str(tmp_path),
                         pin_to_skirt_top_m=0.011)
    assert seen == {'E': 8e10, 'nu': 0.3, 't': 0.003, 'a': 0.011}
    assert isinstance(op, DenseCompliance)
    assert list(tmp_path.glob('compliance_*.npz'))
