"""
Compliance operators: film-node forces (N) to radial skirt deformation h_e (m).

One interface, `deformation_m(nodal_force_n)`, for the rigid skirt, a dense
compliance matrix and its truncated eigen-decomposition (MODEL.md section 5).
Signs: a positive force pushes the skirt inward (a positive film pressure
does), a positive deformation moves the skirt away from the liner (the film
grows). Nodes are numbered row-major over the (n_axial, 2 * n_circ) field.
"""

import numpy as np


def _as_force_vector(nodal_force_n, n_nodes):
    """Return the forces as a flat float array, refusing a wrong size or non-finite values."""
    f = np.asarray(nodal_force_n, dtype=float)
    if n_nodes is not None and f.size != n_nodes:
        raise ValueError(f'nodal_force_n has {f.size} values (shape {f.shape}); '
                         f'the compliance has {n_nodes} nodes')
    if not np.all(np.isfinite(f)):
        raise ValueError('nodal_force_n contains NaN or infinite values')
    return f.reshape(-1)


def _check_compliance(c):
    """Return c as a square float matrix of finite values, or raise naming what is wrong."""
    c = np.asarray(c, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f'compliance matrix has shape {c.shape}: must be square (n, n)')
    if not np.all(np.isfinite(c)):
        raise ValueError('compliance matrix contains NaN or infinite values')
    return c


class TooFewLoadPatterns(ValueError):
    """More load modes were asked for than the sample loads have independent patterns."""

    def __init__(self, rank, independent):
        super().__init__(f'rank = {rank}: the loads span only {independent} independent '
                         'patterns (energies above 1e-14 of the largest)')
        self.independent = independent


class RigidCompliance:
    """A rigid skirt: no deformation whatever the load."""

    matrix = None
    n_nodes = None

    def deformation_m(self, nodal_force_n):
        """Return zeros shaped like the force field."""
        f = np.asarray(nodal_force_n, dtype=float)
        return np.zeros_like(f)


class DenseCompliance:
    """h_e = C F with a full (n, n) compliance matrix in m/N."""

    def __init__(self, compliance_m_per_n, description=''):
        self._c = _check_compliance(compliance_m_per_n)
        self.description = description

    @property
    def matrix(self):
        """Return the compliance matrix C (m/N), C[i, k] = deformation at i per unit force at k."""
        return self._c

    @property
    def n_nodes(self):
        """Return the number of film nodes n."""
        return self._c.shape[0]

    def deformation_m(self, nodal_force_n):
        """Return C F, shaped like the force field."""
        shape = np.shape(nodal_force_n)
        f = _as_force_vector(nodal_force_n, self.n_nodes)
        return (self._c @ f).reshape(shape)


class LowRankCompliance:
    """
    h_e = V diag(lambda) V^T F from the r largest eigenpairs of a symmetric C.

    The truncation error in the matrix 2-norm is lambda_{r+1}, so
    `relative_error` = lambda_{r+1} / lambda_1 bounds |C F - C_r F| / (|C|_2 |F|).
    """

    def __init__(self, eigenvalues_m_per_n, eigenvectors, relative_error, description=''):
        self.eigenvalues_m_per_n = np.asarray(eigenvalues_m_per_n, dtype=float)
        self.eigenvectors = np.ascontiguousarray(eigenvectors, dtype=float)
        if self.eigenvectors.ndim != 2 or \
                self.eigenvectors.shape[1] != self.eigenvalues_m_per_n.size:
            raise ValueError('eigenvectors must be (n, rank) with one column per eigenvalue')
        self.relative_error = float(relative_error)
        self.description = description

    @classmethod
    def from_dense(cls, compliance_m_per_n, rel_error=None, rank=None, symmetry_tol=1e-8):
        """
        Truncate C to the smallest rank with lambda_{r+1} <= rel_error * lambda_1, or to rank.

        Exactly one of rel_error and rank must be given. C must be symmetric
        (to symmetry_tol relative) and positive semi-definite.
        """
        if (rel_error is None) == (rank is None):
            raise ValueError('give exactly one of rel_error or rank')
        if isinstance(compliance_m_per_n, DenseCompliance):
            compliance_m_per_n = compliance_m_per_n.matrix
        c = _check_compliance(compliance_m_per_n)
        scale = np.max(np.abs(c))
        asym = np.max(np.abs(c - c.T)) / scale if scale > 0.0 else 0.0
        if asym > symmetry_tol:
            raise ValueError(f'compliance matrix is not symmetric: max|C - C^T| / max|C| = '
                             f'{asym:.2e} > {symmetry_tol:.0e}')
        lam, vec = np.linalg.eigh(0.5 * (c + c.T))
        lam, vec = lam[::-1], vec[:, ::-1]
        if lam[0] <= 0.0:
            raise ValueError('compliance matrix has no positive eigenvalue')
        if lam[-1] < -1e-10 * lam[0]:
            raise ValueError(f'compliance matrix is not positive semi-definite: smallest '
                             f'eigenvalue {lam[-1]:.3e}, largest {lam[0]:.3e} m/N')
        n = lam.size
        tail = np.append(np.abs(lam[1:]), 0.0) / lam[0]
        if rank is None:
            if not 0.0 < rel_error < 1.0:
                raise ValueError(f'rel_error = {rel_error}: must be in (0, 1)')
            rank = int(np.argmax(tail <= rel_error)) + 1
        elif not 1 <= int(rank) <= n:
            raise ValueError(f'rank = {rank}: must be in [1, {n}]')
        rank = int(rank)
        return cls(lam[:rank], vec[:, :rank], tail[rank - 1],
                   description=f'rank {rank} of {n}')

    @classmethod
    def from_loads(cls, compliance_m_per_n, forces_n, rank):
        """
        Galerkin compliance C_W of the rank leading C-weighted POD modes of sample loads.

        forces_n (m, n): nodal loads the skirt really carries (e.g. every step of
        a cycle). W spans the r force patterns that carry most of the samples'
        elastic energy F^T C F (eigenvectors of the Gram matrix F C F^T), and
        C_W = C W (W^T C W)^-1 W^T C, stored by its eigenpairs. C - C_W is
        positive semi-definite, so C_W never overstates a deformation, it is
        exact for every load in span(W), and for any load F
        |C F - C_W F|_2 <= sqrt(|C|_2 F^T (C - C_W) F) (`error_bound_m`).
        There is no a-priori bound for an arbitrary load (relative_error = 1);
        `load_energy_error` = sqrt(energy left out / energy) of the samples.
        """
        if isinstance(compliance_m_per_n, DenseCompliance):
            compliance_m_per_n = compliance_m_per_n.matrix
        c = _check_compliance(compliance_m_per_n)
        f = np.asarray(forces_n, dtype=float).reshape(-1, c.shape[0])
        f = f[np.any(f != 0.0, axis=1)]
        if not np.all(np.isfinite(f)):
            raise ValueError('forces_n contains NaN or infinite values')
        if not 1 <= int(rank) <= f.shape[0]:
            raise ValueError(f'rank = {rank}: must be in [1, {f.shape[0]}] (non-zero loads)')
        rank = int(rank)
        cf = f @ c                      # rows: C F_j (C is symmetric)
        energy, q = np.linalg.eigh(cf @ f.T)
        energy, q = energy[::-1], q[:, ::-1]
        if energy[rank - 1] <= 1e-14 * energy[0]:
            raise TooFewLoadPatterns(rank, int(np.sum(energy > 1e-14 * energy[0])))
        # B = C W S^-1/2 with W = F^T q_r: C_W = B B^T = U s^2 U^T.
        b = (q[:, :rank].T @ cf).T / np.sqrt(energy[:rank])
        u, s, _ = np.linalg.svd(b, full_matrices=False)
        op = cls(s * s, u, 1.0, description=f'{rank} load modes of {f.shape[0]} loads')
        tail = max(float(np.sum(energy[rank:])), 0.0)
        op.load_energy_error = float(np.sqrt(tail / float(np.sum(energy))))
        op.compliance_norm_m_per_n = float(np.linalg.eigvalsh(0.5 * (c + c.T))[-1])
        return op

    def error_bound_m(self, compliance_m_per_n, nodal_force_n):
        """
        Return sqrt(|C|_2 F^T (C - C_r) F), a bound on |C F - C_r F|_2 for this load.

        Valid when C - C_r is positive semi-definite: true of both the eigen
        truncation and the load basis (from_loads).
        """
        c = _check_compliance(compliance_m_per_n)
        f = _as_force_vector(nodal_force_n, c.shape[0])
        norm = getattr(self, 'compliance_norm_m_per_n', None)
        if norm is None:
            norm = float(np.linalg.eigvalsh(0.5 * (c + c.T))[-1])
        modal = f @ self.eigenvectors
        gap = float(f @ (c @ f)) - float(np.sum(self.eigenvalues_m_per_n * modal * modal))
        return float(np.sqrt(norm * max(gap, 0.0)))

    @property
    def rank(self):
        """Return the number of eigenpairs kept."""
        return self.eigenvalues_m_per_n.size

    @property
    def n_nodes(self):
        """Return the number of film nodes n."""
        return self.eigenvectors.shape[0]

    @property
    def matrix(self):
        """Return the truncated matrix C_r (m/N), formed on demand (n x n)."""
        return (self.eigenvectors * self.eigenvalues_m_per_n) @ self.eigenvectors.T

    def deformation_m(self, nodal_force_n):
        """Return C_r F, shaped like the force field."""
        shape = np.shape(nodal_force_n)
        f = _as_force_vector(nodal_force_n, self.n_nodes)
        modal = self.eigenvalues_m_per_n * (f @ self.eigenvectors)
        return (self.eigenvectors @ modal).reshape(shape)
