"""
Finite-element model of a cylindrical wall segment (3-D linear elasticity).

The wall r in [r_in, r_out], theta in [0, theta_max], y in [0, L] is meshed with
triquadratic 27-node hexahedra (scikit-fem ElementHex2) on a tensor grid in
(r, theta, y) whose nodes are then mapped to x = r cos(theta), z = r sin(theta),
axial = y. Quadratic elements through the thickness carry shell bending without
the shear locking of trilinear bricks. scikit-fem supplies the mesh, the dof
numbering, the isoparametric gradients and the point probes; the element
stiffness is assembled here in one vectorised pass, because scikit-fem's
generic form assembly loops in Python over the 81 x 81 local dof pairs.

Displacement dofs are numbered 3 * scalar_dof + component, components
(x, z, axial) = (0, 1, 2); x points to theta = 0 (the thrust side).
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

# Quadrature order for ElementHex2: 3 Gauss points per direction, exact for
# the stiffness of undistorted elements. scikit-fem's default (2 * maxdeg = 12)
# costs 343 points per element for no useful gain.
_INTORDER = 4


def lame_parameters(youngs_modulus_pa, poisson_ratio):
    """Return the Lame constants (lambda, mu) in Pa of an isotropic material."""
    if not youngs_modulus_pa > 0.0:
        raise ValueError(f'youngs_modulus_pa = {youngs_modulus_pa}: must be > 0 [Pa]')
    if not -1.0 < poisson_ratio < 0.5:
        raise ValueError(f'poisson_ratio = {poisson_ratio}: must be in (-1, 0.5)')
    mu = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
    lam = youngs_modulus_pa * poisson_ratio / ((1.0 + poisson_ratio) * (1.0 - 2.0 * poisson_ratio))
    return lam, mu


def assemble_elasticity(basis, youngs_modulus_pa, poisson_ratio, chunk=400):
    """
    Assemble the linear-elasticity stiffness (N/m) over a scalar scikit-fem basis.

    K[(a, i), (b, j)] = int lam dN_a/dx_i dN_b/dx_j
                        + mu (delta_ij grad N_a . grad N_b + dN_a/dx_j dN_b/dx_i) dV.
    """
    lam, mu = lame_parameters(youngs_modulus_pa, poisson_ratio)
    # grad: (n_local, 3, n_elem, n_qp); dx: (n_elem, n_qp) quadrature weights * |J|.
    grad = np.array([phi[0].grad for phi in basis.basis])
    dx = basis.dx
    edofs = basis.element_dofs
    n_local, dim, n_elem, _ = grad.shape
    eye = np.eye(dim)
    rows, cols, vals = [], [], []
    for start in range(0, n_elem, chunk):
        g = grad[:, :, start:start + chunk]
        w = dx[start:start + chunk]
        gw = g * w[None, None]
        k_lam = np.einsum('aieq,bjeq->eaibj', gw, g)
        k_dot = np.einsum('akeq,bkeq->eab', gw, g)
        k_mu = (np.einsum('eab,ij->eaibj', k_dot, eye)
                + np.einsum('ajeq,bieq->eaibj', gw, g))
        k_e = lam * k_lam + mu * k_mu
        dof = 3 * edofs[:, start:start + chunk].T[:, :, None] + np.arange(dim)[None, None, :]
        dof = dof.reshape(dof.shape[0], -1)
        rows.append(np.repeat(dof, n_local * dim, axis=1).ravel())
        cols.append(np.tile(dof, (1, n_local * dim)).ravel())
        vals.append(k_e.reshape(k_e.shape[0], -1).ravel())
    n_dof = 3 * basis.N
    k = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_dof, n_dof)).tocsr()
    return k


class CylinderWallFe:
    """Stiffness, dof locations and radial probes of a meshed cylindrical wall segment."""

    def __init__(self, radius_nodes_m, theta_nodes_rad, axial_nodes_m,
                 youngs_modulus_pa, poisson_ratio):
        from skfem import Basis, ElementHex2, MeshHex1, MeshHex2

        self.radius_nodes_m = np.asarray(radius_nodes_m, dtype=float)
        self.theta_nodes_rad = np.asarray(theta_nodes_rad, dtype=float)
        self.axial_nodes_m = np.asarray(axial_nodes_m, dtype=float)
        for name, nodes in (('radius_nodes_m', self.radius_nodes_m),
                            ('theta_nodes_rad', self.theta_nodes_rad),
                            ('axial_nodes_m', self.axial_nodes_m)):
            if nodes.ndim != 1 or nodes.size < 2 or np.any(np.diff(nodes) <= 0.0):
                raise ValueError(f'{name}: need >= 2 strictly increasing values')
        if self.radius_nodes_m[0] <= 0.0:
            raise ValueError('radius_nodes_m: the inner radius must be > 0 [m]')
        # Param mesh in (r, theta, y): locates dofs and probe points exactly.
        # The physical mesh shares its connectivity, hence its dof numbering.
        self._param_mesh = MeshHex2.from_mesh(MeshHex1.init_tensor(
            self.radius_nodes_m, self.theta_nodes_rad, self.axial_nodes_m))
        r, th, y = self._param_mesh.doflocs
        physical = MeshHex2(np.array([r * np.cos(th), r * np.sin(th), y]), self._param_mesh.t,
                            sort_t=False)
        self._param_basis = Basis(self._param_mesh, ElementHex2(), intorder=_INTORDER)
        basis = Basis(physical, ElementHex2(), intorder=_INTORDER)
        if not np.array_equal(basis.element_dofs, self._param_basis.element_dofs):
            raise RuntimeError('scikit-fem numbered the mapped mesh differently from its template')
        self.stiffness = assemble_elasticity(basis, youngs_modulus_pa, poisson_ratio)
        # (r, theta, y) of every scalar node; vector dof 3 * node + component.
        self.node_location = self._param_basis.doflocs
        self.n_dof = 3 * basis.N

    def dofs_where(self, mask, components=(0, 1, 2)):
        """Return the dof indices of the given components at nodes where mask is True."""
        nodes = np.flatnonzero(mask)
        return (3 * nodes[:, None] + np.asarray(components)[None, :]).ravel()

    def inward_radial_probe(self, radius_m, theta_rad, axial_m):
        """Return the sparse (n_points, n_dof) map from dofs to -u_r at the given points."""
        pts = np.array(np.broadcast_arrays(radius_m, theta_rad, axial_m), dtype=float)
        pts = pts.reshape(3, -1)
        n = pts.shape[1]
        # Scalar shape-function values depend only on the reference coordinates,
        # so probing the param mesh gives the values of the physical mesh.
        probe = self._param_basis.probes(pts).tocoo()
        cos_t, sin_t = np.cos(pts[1]), np.sin(pts[1])
        rows = np.concatenate([probe.row, probe.row])
        cols = np.concatenate([3 * probe.col, 3 * probe.col + 1])
        vals = np.concatenate([-cos_t[probe.row] * probe.data, -sin_t[probe.row] * probe.data])
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, self.n_dof))

    def compliance(self, load_map, fixed_dofs, columns=None, chunk=200):
        """
        Return C[:, columns] = G K_ff^-1 G[columns]^T (m/N) for G = load_map (n_load, n_dof).

        Row k of G is both the nodal force vector of unit generalized load k and
        the functional that measures its work-conjugate displacement, so C is
        symmetric by construction (Maxwell-Betti) up to rounding. One
        factorisation serves all right-hand sides.
        """
        free = np.setdiff1d(np.arange(self.n_dof), fixed_dofs)
        k_ff = self.stiffness[free][:, free].tocsc()
        g_f = sp.csr_matrix(load_map)[:, free]
        # K_ff is symmetric positive definite: no pivoting, a symmetric ordering.
        lu = spla.splu(k_ff, permc_spec='MMD_AT_PLUS_A', diag_pivot_thresh=0.0,
                       options={'SymmetricMode': True})
        columns = np.arange(g_f.shape[0]) if columns is None else np.asarray(columns)
        c = np.empty((g_f.shape[0], columns.size))
        g_t = g_f[columns].T.tocsc()
        for start in range(0, columns.size, chunk):
            rhs = g_t[:, start:start + chunk].toarray()
            c[:, start:start + chunk] = g_f @ lu.solve(rhs)
        return c
