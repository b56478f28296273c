"""
Import and export of compliance matrices made by external FE tools.

Formats (one node per row of the matrix, any node order, any node set that
covers our lands):
- NPZ: arrays `theta_rad` (n,), `axial_position_m` (n,), `compliance_m_per_n` (n, n).
- CSV: optional '#' comment lines, then n rows of n + 2 comma-separated numbers:
  theta_rad, axial_position_m, C[k, 0], ..., C[k, n - 1].
C[i, k] is the radial deformation at node i (m, positive away from the liner)
per unit radial force at node k (N, positive inward). On load the matrix is
checked (shape, finite, symmetric, positive diagonal, plausible magnitude) and
interpolated onto our grid as C_ours = P C P^T, P the linear interpolation
from their nodes to ours (one Delaunay triangulation per land).
"""

from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.spatial import Delaunay, QhullError

from .fe_skirt import film_node_coordinates
from .operators import DenseCompliance

UNIT_SCALE = {'m/N': 1.0, 'mm/N': 1e-3, 'um/N': 1e-6}
# An aluminium skirt a few mm thick deforms by 1e-10..1e-7 m per N of nodal
# load (our FE model: 1.3e-9..2.1e-7 m/N at the default grid). Outside these
# bounds the numbers are almost surely in other units or a stiffness matrix.
PLAUSIBLE_DIAGONAL_M_PER_N = (1e-14, 1e-5)
_NPZ_KEYS = ('theta_rad', 'axial_position_m', 'compliance_m_per_n')


class MatrixImportError(ValueError):
    """An external compliance matrix that cannot be used, with the reason."""


def read_npz(path):
    """Return (theta_rad, axial_position_m, compliance) as stored in an NPZ file, unchecked."""
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in _NPZ_KEYS if k not in data.files]
            if missing:
                raise MatrixImportError(f'{path}: missing array(s) {", ".join(missing)}; '
                                        f'an NPZ compliance needs {", ".join(_NPZ_KEYS)}')
            return tuple(np.array(data[k], dtype=float) for k in _NPZ_KEYS)
    except (OSError, ValueError) as err:
        if isinstance(err, MatrixImportError):
            raise
        raise MatrixImportError(f'{path}: not a readable NPZ file ({err})') from err


def read_csv(path):
    """Return (theta_rad, axial_position_m, compliance) from the documented CSV layout."""
    try:
        table = np.loadtxt(path, delimiter=',', comments='#', ndmin=2)
    except (OSError, ValueError) as err:
        raise MatrixImportError(f'{path}: not a readable numeric CSV ({err})') from err
    n_rows, n_cols = table.shape
    if n_cols != n_rows + 2:
        raise MatrixImportError(
            f'{path}: {n_rows} rows of {n_cols} columns; the layout is n rows of n + 2 columns '
            '(theta_rad, axial_position_m, then row k of C)')
    return table[:, 0], table[:, 1], table[:, 2:]


def check_compliance(theta_rad, axial_position_m, compliance, units='m/N', symmetry_tol=1e-3,
                     source='compliance'):
    """Return (theta, y, C in m/N symmetrised) or raise MatrixImportError naming the fault."""
    if units not in UNIT_SCALE:
        raise MatrixImportError(f'units = {units!r}: must be one of {", ".join(UNIT_SCALE)}')
    c = np.asarray(compliance, dtype=float)
    theta = np.asarray(theta_rad, dtype=float).ravel()
    y = np.asarray(axial_position_m, dtype=float).ravel()
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise MatrixImportError(f'{source}: matrix has shape {c.shape}, must be square (n, n)')
    n = c.shape[0]
    if theta.size != n or y.size != n:
        raise MatrixImportError(f'{source}: {n} x {n} matrix but {theta.size} theta_rad and '
                                f'{y.size} axial_position_m values; need one per node')
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(theta)) and np.all(np.isfinite(y))):
        raise MatrixImportError(f'{source}: contains NaN or infinite values')
    if theta.min() < -1e-9 or theta.max() > np.pi + 1e-9:
        hint = ' (it looks like degrees)' if theta.max() <= 180.0 + 1e-9 else ''
        raise MatrixImportError(f'{source}: theta_rad spans [{theta.min():.4g}, '
                                f'{theta.max():.4g}], must lie in [0, pi]{hint}')
    if len(set(zip(theta.round(12), y.round(12)))) != n:
        raise MatrixImportError(f'{source}: two nodes share the same (theta_rad, '
                                'axial_position_m)')
    c = c * UNIT_SCALE[units]
    diag = np.diag(c)
    if np.any(diag <= 0.0):
        k = int(np.argmin(diag))
        raise MatrixImportError(f'{source}: diagonal must be positive, C[{k}, {k}] = '
                                f'{diag[k]:.3e}')
    low, high = PLAUSIBLE_DIAGONAL_M_PER_N
    if diag.max() > high:
        raise MatrixImportError(
            f'{source}: largest diagonal {diag.max():.3e} m/N is implausibly soft for a skirt '
            f'(> {high:.0e} m/N); values in mm/N or um/N? pass units="mm/N" or "um/N". '
            'A stiffness matrix (N/m) must be inverted first')
    if diag.max() < low:
        raise MatrixImportError(f'{source}: largest diagonal {diag.max():.3e} m/N is '
                                f'implausibly stiff (< {low:.0e} m/N); check the units')
    asym = np.max(np.abs(c - c.T)) / np.max(np.abs(c))
    if asym > symmetry_tol:
        i, k = np.unravel_index(np.argmax(np.abs(c - c.T)), c.shape)
        raise MatrixImportError(f'{source}: not symmetric, max|C - C^T| / max|C| = {asym:.2e} '
                                f'> {symmetry_tol:.0e} (worst at C[{i}, {k}])')
    return theta, y, 0.5 * (c + c.T)


def _land_interpolation(src_xy, dst_xy, source):
    """Return (rows into dst, cols into src, weights) of linear interpolation in one land."""
    # Scale both coordinates to about [0, 1] so that the hull tolerance is relative.
    lo = src_xy.min(axis=0)
    span = np.where(np.ptp(src_xy, axis=0) > 0.0, np.ptp(src_xy, axis=0), 1.0)
    src, dst = (src_xy - lo) / span, (dst_xy - lo) / span
    try:
        tri = Delaunay(src)
    except QhullError as err:
        raise MatrixImportError(
            f'{source}: cannot triangulate the nodes of a land ({err})') from err
    simplex = tri.find_simplex(dst, tol=1e-9)
    if np.any(simplex < 0):
        k = int(np.flatnonzero(simplex < 0)[0])
        raise MatrixImportError(f'{source}: its nodes do not cover our grid node at '
                                f'{dst_xy[k, 0]:.4g} m arc length, y = {dst_xy[k, 1]:.4g} m')
    t = tri.transform[simplex]
    bary = np.einsum('nij,nj->ni', t[:, :2], dst - t[:, 2])
    w = np.column_stack([bary, 1.0 - bary.sum(axis=1)])
    # Points on an edge or a vertex: drop rounding-level weights, renormalise.
    w[np.abs(w) < 1e-12] = 0.0
    w = np.clip(w, 0.0, None)
    w /= w.sum(axis=1, keepdims=True)
    rows = np.repeat(np.arange(dst.shape[0]), 3)
    return rows, tri.simplices[simplex].ravel(), w.ravel()


def interpolation_matrix(src_theta_rad, src_axial_m, dst_theta_rad, dst_axial_m, radius_m,
                         source='compliance'):
    """
    Return the sparse P (n_dst, n_src): values at our nodes from values at theirs.

    Thrust (theta < pi/2) and anti-thrust nodes are triangulated separately in
    (R theta, y) so that no triangle spans the film-free gap between the lands.
    """
    src_xy = np.column_stack([radius_m * np.asarray(src_theta_rad), src_axial_m])
    dst_xy = np.column_stack([radius_m * np.asarray(dst_theta_rad), dst_axial_m])
    rows, cols, vals = [], [], []
    for side in (np.less, np.greater_equal):
        src_idx = np.flatnonzero(side(src_theta_rad, 0.5 * np.pi))
        dst_idx = np.flatnonzero(side(dst_theta_rad, 0.5 * np.pi))
        if dst_idx.size == 0:
            continue
        if src_idx.size < 3:
            raise MatrixImportError(f'{source}: fewer than 3 nodes on the '
                                    f'{"thrust" if side is np.less else "anti-thrust"} side')
        r, c, v = _land_interpolation(src_xy[src_idx], dst_xy[dst_idx], source)
        rows.append(dst_idx[r])
        cols.append(src_idx[c])
        vals.append(v)
    p = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(dst_theta_rad), len(src_theta_rad)))
    return p.tocsr()


def load_compliance(path, grid, units='m/N', symmetry_tol=1e-3):
    """Read, check and interpolate an external compliance (.npz or .csv) onto grid."""
    path = Path(path)
    if path.suffix.lower() == '.npz':
        raw = read_npz(path)
    elif path.suffix.lower() == '.csv':
        raw = read_csv(path)
    else:
        raise MatrixImportError(f'{path}: unknown format {path.suffix!r}; use .npz or .csv')
    theta, y, c = check_compliance(*raw, units=units, symmetry_tol=symmetry_tol,
                                   source=str(path))
    our_theta, our_y = film_node_coordinates(grid)
    p = interpolation_matrix(theta, y, our_theta, our_y, grid.radius_m, source=str(path))
    c_ours = p @ (p @ c).T
    return DenseCompliance(0.5 * (c_ours + c_ours.T), description=f'imported from {path}')


def _checked_for_save(compliance_m_per_n, theta_rad, axial_position_m):
    c = getattr(compliance_m_per_n, 'matrix', compliance_m_per_n)
    theta, y, c = check_compliance(theta_rad, axial_position_m, c, source='matrix to save')
    return theta, y, c


def save_npz(path, compliance_m_per_n, theta_rad, axial_position_m):
    """Write C (matrix or operator) with per-node coordinates in the NPZ layout."""
    theta, y, c = _checked_for_save(compliance_m_per_n, theta_rad, axial_position_m)
    np.savez(path, theta_rad=theta, axial_position_m=y, compliance_m_per_n=c)


def save_csv(path, compliance_m_per_n, theta_rad, axial_position_m):
    """Write C (matrix or operator) with per-node coordinates in the CSV layout."""
    theta, y, c = _checked_for_save(compliance_m_per_n, theta_rad, axial_position_m)
    header = 'skirt_ros compliance: theta_rad, axial_position_m, then row k of C [m/N]'
    np.savetxt(path, np.column_stack([theta, y, c]), delimiter=',', fmt='%.17g',
               header=header)
