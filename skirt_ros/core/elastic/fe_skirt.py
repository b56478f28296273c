"""
Compliance matrix of the piston skirt from our own FE model (MODEL.md section 5).

The skirt wall is the half cylinder theta in [0, pi], y in [0, L], r in
[R - t, R] (R = grid.radius_m, the film side), with symmetry u_theta = 0 on the
theta = 0 and theta = pi planes, held (all displacements zero) on a circular
patch of radius boss_radius_m around the pin axis (theta = pi/2, y = a), and,
with top_edge = 'clamped', at the skirt top where the much stiffer crown and
ring belt carry it. The unit load of film node k is a pressure shaped like its
bilinear hat on the Reynolds grid, with total force 1 N; the deformation of
node i is the hat-weighted mean of the inward radial displacement. Hats give a
load of finite area, so C converges under mesh refinement (a point force on a
solid does not), and their areas are the trapezoid areas of grid.node_area_m2.
"""

import logging
import time

import numpy as np
import scipy.sparse as sp

from . import cache
from .operators import DenseCompliance

_log = logging.getLogger(__name__)

TOP_EDGES = ('clamped', 'free')


def film_node_coordinates(grid):
    """Return (theta_rad, axial_position_m) of every film node, row-major over grid.shape."""
    theta, y = np.meshgrid(grid.theta_rad, grid.axial_position_m)
    return theta.ravel(), y.ravel()


def _theta_mesh_nodes(skirt_angle_rad, elements_per_land, gap_element_ratio=2.0):
    """
    Return FE theta nodes on [0, pi], mirror-symmetric, with nodes on both land edges.

    Elements between the lands (no film there) are gap_element_ratio times wider.
    """
    gap = np.pi - 2.0 * skirt_angle_rad
    land_element = skirt_angle_rad / elements_per_land
    n_gap = max(4, int(round(gap / (gap_element_ratio * land_element))))
    land = np.linspace(0.0, skirt_angle_rad, elements_per_land + 1)
    between = np.linspace(skirt_angle_rad, np.pi - skirt_angle_rad, n_gap + 1)
    return np.concatenate([land, between[1:-1], np.pi - land[::-1]])


def hat_load_weights(grid, gauss_points=3):
    """
    Return (H, radius, theta, y): H (n_nodes, n_q) maps wall values at points q to nodes.

    Row k of H holds w_q phi_k(q) / A_k, with Gauss points on every Reynolds
    cell of both lands, phi_k the bilinear hat of node k and A_k = sum_q w_q phi_k(q)
    its area, so H @ u is the hat-weighted mean of u around each node.
    """
    gp, gw = np.polynomial.legendre.leggauss(gauss_points)
    s, ws = 0.5 * (gp + 1.0), 0.5 * gw
    y_nodes = grid.axial_position_m
    n_cols = grid.theta_rad.size
    rows, cols, vals, thetas, ys, weights = [], [], [], [], [], []
    q = 0
    for land in grid.land_slices:
        col_idx = np.arange(n_cols)[land]
        th_nodes = grid.theta_rad[land]
        for i in range(y_nodes.size - 1):
            dy = y_nodes[i + 1] - y_nodes[i]
            for j in range(th_nodes.size - 1):
                dth = th_nodes[j + 1] - th_nodes[j]
                sy, st = np.meshgrid(s, s, indexing='ij')
                w = np.outer(ws, ws).ravel() * grid.radius_m * dth * dy
                sy, st = sy.ravel(), st.ravel()
                corners = (((i, j), (1 - sy) * (1 - st)), ((i, j + 1), (1 - sy) * st),
                           ((i + 1, j), sy * (1 - st)), ((i + 1, j + 1), sy * st))
                qs = q + np.arange(w.size)
                for (ci, cj), phi in corners:
                    rows.append(np.full(w.size, ci * n_cols + col_idx[cj]))
                    cols.append(qs)
                    vals.append(w * phi)
                thetas.append(th_nodes[j] + st * dth)
                ys.append(y_nodes[i] + sy * dy)
                weights.append(w)
                q += w.size
    n_nodes = y_nodes.size * n_cols
    h = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_nodes, q))
    area = np.asarray(h.sum(axis=1)).ravel()
    h = sp.diags(1.0 / area) @ h
    theta, y = np.concatenate(thetas), np.concatenate(ys)
    return h.tocsr(), np.full(q, grid.radius_m), theta, y


def default_mesh(grid):
    """
    Return (elements_per_land, axial_elements) for a positive definite C.

    A quadratic element spans two node spacings; these counts give the FE
    surface at least one node more than the film grid in each direction (the
    clamped top row included), since a coarser FE surface leaves C
    rank-deficient, only positive semi-definite.
    """
    return (max(2, -(-grid.n_circumferential // 2)), max(2, -(-(grid.n_axial + 1) // 2)))


def mirror_index(grid):
    """Return the node permutation theta -> pi - theta (thrust <-> anti-thrust land)."""
    n_cols = grid.theta_rad.size
    idx = np.arange(grid.n_axial * n_cols).reshape(grid.n_axial, n_cols)
    return idx[:, ::-1].ravel()


def fe_compliance_matrix(grid, youngs_modulus_pa, poisson_ratio, wall_thickness_m,
                         pin_to_skirt_top_m, boss_radius_m=0.010, top_edge='clamped',
                         elements_per_land=None, axial_elements=None, radial_elements=1,
                         gauss_points=3, mirror_symmetry=True):
    """
    Build the (n, n) compliance (m/N) of the skirt on grid's film nodes; no caching.

    The model is symmetric about the pin plane theta = pi/2, so by default only
    the thrust-land columns are solved and the anti-thrust ones are mirrored:
    C[i, m(k)] = C[m(i), k].
    """
    from .fe_wall import CylinderWallFe

    mesh_land, mesh_axial = default_mesh(grid)
    elements_per_land = mesh_land if elements_per_land is None else elements_per_land
    axial_elements = mesh_axial if axial_elements is None else axial_elements

    radius_m = grid.radius_m
    if not 0.0 < wall_thickness_m < radius_m:
        raise ValueError(f'elastic.wall_thickness_m = {wall_thickness_m}: must be in '
                         f'(0, {radius_m}) [m]')
    if top_edge not in TOP_EDGES:
        raise ValueError(f'top_edge = {top_edge!r}: must be one of {", ".join(TOP_EDGES)}')
    if not 0.0 <= pin_to_skirt_top_m <= grid.skirt_length_m:
        raise ValueError(f'piston.pin_to_skirt_top_m = {pin_to_skirt_top_m}: must be in '
                         f'[0, {grid.skirt_length_m}] [m]')
    if not boss_radius_m > 0.0:
        raise ValueError(f'boss_radius_m = {boss_radius_m}: must be > 0 [m]')
    for name, value in (('elements_per_land', elements_per_land),
                        ('axial_elements', axial_elements),
                        ('radial_elements', radial_elements)):
        if int(value) < 1:
            raise ValueError(f'{name} = {value}: must be >= 1')
    fe = CylinderWallFe(np.linspace(radius_m - wall_thickness_m, radius_m, radial_elements + 1),
                        _theta_mesh_nodes(grid.skirt_angle_rad, int(elements_per_land)),
                        np.linspace(0.0, grid.skirt_length_m, int(axial_elements) + 1),
                        youngs_modulus_pa, poisson_ratio)
    r, th, y = fe.node_location
    on_plane = np.isclose(th, 0.0, atol=1e-12) | np.isclose(th, np.pi, atol=1e-12)
    mid_radius_m = radius_m - 0.5 * wall_thickness_m
    in_boss = (mid_radius_m * (th - 0.5 * np.pi)) ** 2 + (y - pin_to_skirt_top_m) ** 2 \
        <= boss_radius_m ** 2 * (1.0 + 1e-12)
    if not np.any(in_boss):
        raise ValueError(f'boss_radius_m = {boss_radius_m} holds no FE node: refine the mesh '
                         'or enlarge the boss')
    fixed = [fe.dofs_where(on_plane, [1]), fe.dofs_where(in_boss)]
    if top_edge == 'clamped':
        fixed.append(fe.dofs_where(np.isclose(y, 0.0, atol=1e-12)))
    h, rq, thq, yq = hat_load_weights(grid, gauss_points)
    load_map = h @ fe.inward_radial_probe(rq, thq, yq)
    fixed = np.unique(np.concatenate(fixed))
    if not mirror_symmetry:
        return fe.compliance(load_map, fixed)
    n = load_map.shape[0]
    mirror = mirror_index(grid)
    thrust = np.arange(n).reshape(grid.shape)[:, grid.land_slices[0]].ravel()
    c = np.empty((n, n))
    c[:, thrust] = fe.compliance(load_map, fixed, columns=thrust)
    c[:, mirror[thrust]] = c[mirror][:, thrust]
    return c


def build_fe_compliance(grid, youngs_modulus_pa, poisson_ratio, wall_thickness_m,
                        pin_to_skirt_top_m=0.0125, boss_radius_m=0.010, top_edge='clamped',
                        elements_per_land=None, axial_elements=None, radial_elements=1,
                        gauss_points=3, cache_dir=None, use_cache=True):
    """
    Return the FE compliance as a DenseCompliance, from the disk cache when valid.

    The cache key hashes the film grid, the wall geometry, the mesh and the
    material; cache_dir defaults to cache.default_cache_dir(). A cache file that
    is unreadable or fails its checksum is rebuilt and overwritten.
    """
    mesh_land, mesh_axial = default_mesh(grid)
    elements_per_land = mesh_land if elements_per_land is None else elements_per_land
    axial_elements = mesh_axial if axial_elements is None else axial_elements
    params = {
        'theta_rad': np.asarray(grid.theta_rad, dtype=float),
        'axial_position_m': np.asarray(grid.axial_position_m, dtype=float),
        'radius_m': float(grid.radius_m), 'skirt_length_m': float(grid.skirt_length_m),
        'skirt_angle_rad': float(grid.skirt_angle_rad),
        'youngs_modulus_pa': float(youngs_modulus_pa), 'poisson_ratio': float(poisson_ratio),
        'wall_thickness_m': float(wall_thickness_m),
        'pin_to_skirt_top_m': float(pin_to_skirt_top_m), 'boss_radius_m': float(boss_radius_m),
        'top_edge': str(top_edge), 'elements_per_land': int(elements_per_land),
        'axial_elements': int(axial_elements), 'radial_elements': int(radial_elements),
        'gauss_points': int(gauss_points),
    }
    n = grid.theta_rad.size * grid.axial_position_m.size
    key = cache.cache_key(params)
    path = cache.cache_path(cache_dir or cache.default_cache_dir(), key)
    if use_cache:
        matrix, reason = cache.load_cached(path, key, (n, n))
        if matrix is not None:
            return DenseCompliance(matrix, description=f'FE skirt (cached {path})')
        if reason != 'no cache file':
            _log.warning('rebuilding the FE compliance: %s', reason)
    start = time.perf_counter()
    matrix = fe_compliance_matrix(
        grid, youngs_modulus_pa, poisson_ratio, wall_thickness_m, pin_to_skirt_top_m,
        boss_radius_m=boss_radius_m, top_edge=top_edge, elements_per_land=elements_per_land,
        axial_elements=axial_elements, radial_elements=radial_elements,
        gauss_points=gauss_points)
    # Maxwell-Betti holds to rounding; remove the rounding so C is exactly symmetric.
    matrix = 0.5 * (matrix + matrix.T)
    seconds = time.perf_counter() - start
    if use_cache:
        cache.store(path, key, matrix)
    return DenseCompliance(matrix, description=f'FE skirt (built in {seconds:.2f} s)')
