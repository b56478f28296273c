"""FE skirt model: analytic ring, Maxwell-Betti, definiteness, convergence, signs."""

import numpy as np
import pytest

from skirt_ros.core.elastic import fe_compliance_matrix
from skirt_ros.core.elastic.fe_skirt import hat_load_weights
from skirt_ros.core.elastic.fe_wall import assemble_elasticity, CylinderWallFe
from skirt_ros.core.geometry import SkirtGrid

E_PA, NU = 7.0e10, 0.33
WALL_M, PIN_M = 0.004, 0.0125


def coarse_grid(n_axial=5, n_circ=4):
    return SkirtGrid(n_axial, n_circ, 0.0338, 37.5, 0.0415 - 20.5e-6)


def coarse_compliance(grid=None, **kwargs):
    return fe_compliance_matrix(grid or coarse_grid(), kwargs.pop('youngs_modulus_pa', E_PA),
                                NU, WALL_M, PIN_M, **kwargs)


def test_vectorised_assembly_equals_scikit_fem_linear_elasticity():
    from skfem import asm, Basis, ElementHex1, ElementVector, MeshHex1
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    m = MeshHex1.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 2, 2), [0, 0.5])
    p = m.doflocs.copy()
    p[0] += 0.1 * p[1] * p[2]   # distort the bricks so the Jacobian varies
    p[2] += 0.05 * p[0] ** 2
    m = MeshHex1(p, m.t)
    vector_basis = Basis(m, ElementVector(ElementHex1()), intorder=4)
    # scikit-fem numbers vector dofs 3 * node + component, as we do.
    assert np.array_equal(vector_basis.split_indices()[1], 3 * np.arange(m.nvertices) + 1)
    k_ref = asm(linear_elasticity(*lame_parameters(E_PA, 0.3)), vector_basis)
    k = assemble_elasticity(Basis(m, ElementHex1(), intorder=4), E_PA, 0.3)
    assert abs(k - k_ref).max() <= 1e-12 * abs(k_ref).max()


def test_pinched_ring_matches_thin_ring_theory_in_plane_strain():
    """Opposed forces P on a ring: change of diameter 0.1488 P R^3 / (E' I), E' = E/(1-nu^2)."""
    mean_radius_m, thickness_m, width_m = 0.04, 0.002, 0.002
    fe = CylinderWallFe([mean_radius_m - thickness_m / 2, mean_radius_m + thickness_m / 2],
                        np.linspace(0.0, np.pi, 33), [0.0, width_m], E_PA, NU)
    r, th, y = fe.node_location
    fixed = np.concatenate([
        fe.dofs_where(np.isclose(th, 0.0) | np.isclose(th, np.pi), [1]),  # symmetry planes
        fe.dofs_where(np.isclose(th, 0.5 * np.pi), [0]),  # symmetry about the pin plane
        fe.dofs_where(np.ones(th.shape, bool), [2])])  # plane strain: no axial displacement
    # A uniform line load along the width at the mid-surface, by Gauss quadrature.
    gp, gw = np.polynomial.legendre.leggauss(3)
    y_q, w_q = 0.5 * width_m * (gp + 1.0), 0.5 * gw
    load = np.vstack([fe.inward_radial_probe(mean_radius_m, t, y_q).T @ w_q
                      for t in (0.0, np.pi)])
    c = fe.compliance(load, fixed)
    # The half model carries half of each force on its symmetry plane: unit loads
    # here are P = 2 N on the whole ring.
    change_of_diameter_m = c.sum()
    p_n = 2.0
    second_moment_m4 = width_m * thickness_m ** 3 / 12.0
    analytic_m = 0.1488 * p_n * mean_radius_m ** 3 / (E_PA / (1 - NU ** 2) * second_moment_m4)
    assert change_of_diameter_m == pytest.approx(analytic_m, rel=0.01)


def test_compliance_is_symmetric_and_positive_definite():
    c = coarse_compliance(mirror_symmetry=False)
    asym = np.abs(c - c.T).max() / np.abs(c).max()
    assert asym < 1e-8
    eig = np.linalg.eigvalsh(0.5 * (c + c.T))
    assert eig[0] > 1e-8 * eig[-1]


def test_mirror_shortcut_equals_the_full_solve():
    grid = coarse_grid()
    full = coarse_compliance(grid, mirror_symmetry=False)
    mirrored = coarse_compliance(grid)
    assert np.abs(mirrored - full).max() <= 1e-10 * np.abs(full).max()


def test_hat_areas_are_the_grid_node_areas():
    grid = coarse_grid(6, 5)
    h, radius, theta, y = hat_load_weights(grid)
    # Rows of H are normalised: H @ 1 = 1 at every node (a mean).
    np.testing.assert_allclose(h @ np.ones(h.shape[1]), 1.0, rtol=1e-13)
    # Sum of weights = area of the lands on the modelled half.
    weights = np.zeros(h.shape[1])
    for k, area in enumerate(grid.node_area_m2.ravel()):
        weights += area * h[k].toarray().ravel()
    assert weights.sum() == pytest.approx(grid.node_area_m2.sum(), rel=1e-13)


def test_pressure_on_the_thrust_land_opens_the_film_most_at_the_free_bottom():
    grid = coarse_grid(7, 5)
    c = coarse_compliance(grid)
    force_n = np.zeros(grid.shape)
    force_n[:, grid.land_slices[0]] = 1e6 * grid.node_area_m2[:, grid.land_slices[0]]
    h_e = (c @ force_n.ravel()).reshape(grid.shape)
    thrust = h_e[:, grid.land_slices[0]]
    assert np.all(thrust[1:] > 0.0)  # film grows where the land is pushed in
    assert np.argmax(thrust.max(axis=1)) == grid.n_axial - 1  # clamped top, free bottom
    assert thrust.max() > 10.0 * np.abs(h_e[:, grid.land_slices[1]]).max()


def test_compliance_scales_as_one_over_youngs_modulus_rigid_limit():
    grid = coarse_grid()
    c = coarse_compliance(grid)
    c_stiff = coarse_compliance(grid, youngs_modulus_pa=1e3 * E_PA)
    np.testing.assert_allclose(c_stiff * 1e3, c, rtol=1e-9, atol=1e-9 * np.abs(c).max())


def test_land_centre_compliance_converges_under_mesh_refinement():
    grid = coarse_grid()
    node = 2 * grid.shape[1] + 1  # mid-skirt row, inside the thrust land
    diag = []
    for factor in (1, 2, 4):
        c = coarse_compliance(grid, elements_per_land=2 * factor, axial_elements=3 * factor)
        diag.append(c[node, node])
    d1, d2 = diag[0] - diag[1], diag[1] - diag[2]
    rate = np.log2(abs(d1 / d2))
    print(f'land-centre compliance {diag} m/N, observed rate {rate:.2f}')
    assert abs(d2) < abs(d1)
    # First order: the clamped boss patch is resolved node by node (O(h) edge).
    assert 0.7 < rate < 4.0
    assert abs(d2) / diag[2] < 0.05


def test_thick_cylinder_under_internal_pressure_matches_lame_in_plane_strain():
    """u_r(r) = (1 + nu) p a^2 / (E (b^2 - a^2)) ((1 - 2 nu) r + b^2 / r), plane strain."""
    a_m, b_m, length_m, p_pa = 0.03, 0.045, 0.002, 1.0
    fe = CylinderWallFe(np.linspace(a_m, b_m, 3), np.linspace(0.0, np.pi, 17), [0.0, length_m],
                        E_PA, NU)
    r, th, y = fe.node_location
    fixed = np.concatenate([
        fe.dofs_where(np.isclose(th, 0.0) | np.isclose(th, np.pi), [1]),
        fe.dofs_where(np.isclose(th, 0.5 * np.pi), [0]),
        fe.dofs_where(np.ones(th.shape, bool), [2])])
    # Unit inward pressure on the inner surface, Gauss points per element in theta and y.
    gp, gw = np.polynomial.legendre.leggauss(4)
    edges = fe.theta_nodes_rad
    th_q = (0.5 * (edges[:-1, None] + edges[1:, None])
            + 0.5 * np.diff(edges)[:, None] * gp[None, :]).ravel()
    w_th = (0.5 * np.diff(edges)[:, None] * gw[None, :]).ravel()
    y_q, w_y = 0.5 * length_m * (gp + 1.0), 0.5 * length_m * gw
    th_qq, y_qq = np.meshgrid(th_q, y_q, indexing='ij')
    w_qq = a_m * np.outer(w_th, w_y)
    pressure_load = fe.inward_radial_probe(a_m, th_qq.ravel(), y_qq.ravel()).T @ w_qq.ravel()
    probes = fe.inward_radial_probe(np.array([a_m, b_m]), np.pi / 4, 0.5 * length_m)
    c = fe.compliance(np.vstack([pressure_load, probes.toarray()]), fixed)
    # Internal pressure p pushes outward: u_r = p * C[probe, load] (C gives -u_r for inward load).
    u_r_m = p_pa * c[1:, 0]
    radius = np.array([a_m, b_m])
    lame_m = ((1 + NU) * p_pa * a_m ** 2 / (E_PA * (b_m ** 2 - a_m ** 2))
              * ((1 - 2 * NU) * radius + b_m ** 2 / radius))
    np.testing.assert_allclose(u_r_m, lame_m, rtol=1e-3)  # measured 1.2e-4
