"""
Mass-conserving Reynolds equation (JFO / Elrod-Adams cavitation) on a structured grid.

Finite volumes on the nodes: each node owns a cell (half cells on the edges).
The flux per unit width across a face in the sliding direction s is

    q_s = -k dp/ds + (u / 2) h_face theta_upwind,   k = h_face^3 / (12 mu),

theta being the fill fraction (oil content r = theta h); across the other
direction c only the Poiseuille part flows. Every node is either active
(p unknown, theta = 1) or cavitated (p = p_cav, theta unknown); an active-set
iteration switches nodes until p >= p_cav and theta <= 1 everywhere, which is
the complementarity problem of the JFO theory. The scheme is conservative by
construction (one flux per face), continuous across the switch of a node
(theta -> 1), and second order where the film is full.

Storage (transient) terms are s * (a0 * theta h - r_hist) per cell: s = 1/dt,
a0 = 1 and r_hist = r_old is backward Euler; the skirt stepper passes BDF2.

Internally arrays are (n_s, n_c): axis 0 is the sliding direction, unknowns are
numbered with c fastest so the matrix is banded with bandwidth n_c; LAPACK's
band LU solves it. Periodic s (journal bearings) breaks the band and uses
SuperLU instead.
"""

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack
import scipy.sparse as sp
import scipy.sparse.linalg as spla

NEUMANN = 'neumann'
DIRICHLET = 'dirichlet'

# A film below this floor [m] is treated as this floor in the conductance (mixed contact).
H_FLOOR_M = 1e-9


def _cell_widths(n, spacing, closed):
    """Return the widths of node cells: half cells at the ends unless the direction is closed."""
    w = np.full(n, float(spacing))
    if not closed and n > 1:
        w[0] = w[-1] = 0.5 * spacing
    return w


class ReynoldsGrid:
    """
    Node grid of one Reynolds problem and its boundary types.

    s (axis 0) is the sliding direction: its two end rows carry imposed
    pressures unless periodic_s. c (axis 1) ends are NEUMANN (zero gradient)
    or DIRICHLET (imposed pressure). n_c = 1 is a 1-D problem of unit width.
    """

    def __init__(self, n_s, n_c, ds, dc, *, periodic_s=False, c_lo=NEUMANN, c_hi=NEUMANN):
        if n_s < 3 or n_c < 1:
            raise ValueError(f'grid {n_s} x {n_c}: needs n_s >= 3 and n_c >= 1')
        self.n_s, self.n_c = int(n_s), int(n_c)
        self.ds, self.dc = float(ds), float(dc)
        self.periodic_s = bool(periodic_s)
        self.n = self.n_s * self.n_c
        self.w_s = _cell_widths(self.n_s, ds, periodic_s)
        self.w_c = _cell_widths(self.n_c, dc, False) if n_c > 1 else np.ones(1)
        self.area = np.outer(self.w_s, self.w_c)
        dirichlet = np.zeros((self.n_s, self.n_c), dtype=bool)
        if not periodic_s:
            dirichlet[0, :] = dirichlet[-1, :] = True
        if n_c > 1:
            if c_lo == DIRICHLET:
                dirichlet[:, 0] = True
            if c_hi == DIRICHLET:
                dirichlet[:, -1] = True
        self.dirichlet = dirichlet
        self.n_s_faces = self.n_s if periodic_s else self.n_s - 1

    def s_face_mean(self, a):
        """Mean of a node array on the s faces (face f between node f and f + 1)."""
        if self.periodic_s:
            return 0.5 * (a + np.roll(a, -1, axis=0))
        return 0.5 * (a[:-1] + a[1:])

    def c_face_mean(self, a):
        """Mean of a node array on the c faces."""
        return 0.5 * (a[:, :-1] + a[:, 1:])


def _shifted(w, axis, k, periodic):
    """Array whose element i is w[i + k] along axis (zero past the ends unless periodic)."""
    if periodic:
        return np.roll(w, -k, axis=axis)
    out = np.zeros_like(w)
    if axis == 0:
        if k > 0:
            out[:-k] = w[k:]
        else:
            out[-k:] = w[:k]
    elif k > 0:
        out[:, :-k] = w[:, k:]
    else:
        out[:, -k:] = w[:, :k]
    return out


class Diagonals:
    """Five-point operator by its diagonals: y = d0 z + sp z(i+1) + sm z(i-1) + cp + cm."""

    def __init__(self, grid):
        self.grid = grid
        shape = (grid.n_s, grid.n_c)
        self.d0, self.sp, self.sm = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.cp, self.cm = np.zeros(shape), np.zeros(shape)

    def matvec(self, z):
        """Apply the operator to a node array."""
        y = self.d0 * z
        if self.grid.periodic_s:
            y += self.sp * np.roll(z, -1, axis=0) + self.sm * np.roll(z, 1, axis=0)
        else:
            y[:-1] += self.sp[:-1] * z[1:]
            y[1:] += self.sm[1:] * z[:-1]
        if self.grid.n_c > 1:
            y[:, :-1] += self.cp[:, :-1] * z[:, 1:]
            y[:, 1:] += self.cm[:, 1:] * z[:, :-1]
        return y

    def column_combination(self, other, w_self, w_other):
        """Operator whose column m is w_self[m] * self[:, m] + w_other[m] * other[:, m]."""
        out = Diagonals(self.grid)
        per = self.grid.periodic_s
        out.d0 = self.d0 * w_self + other.d0 * w_other
        # Row i of sp refers to column i + 1 (s), of cp to column j + 1 (c), and so on.
        for name, axis, k in (('sp', 0, 1), ('sm', 0, -1), ('cp', 1, 1), ('cm', 1, -1)):
            if axis == 1 and self.grid.n_c == 1:
                continue
            ws = _shifted(w_self, axis, k, per and axis == 0)
            wo = _shifted(w_other, axis, k, per and axis == 0)
            setattr(out, name, getattr(self, name) * ws + getattr(other, name) * wo)
        return out

    def factor(self):
        """Factorise (band LU, or SuperLU when s is periodic); return an object with solve(b)."""
        return Factorization(self)


class Factorization:
    """LU factors of a Diagonals operator."""

    def __init__(self, op):
        grid = op.grid
        n, n_c = grid.n, grid.n_c
        self.shape = (grid.n_s, n_c)
        if grid.periodic_s:
            idx = np.arange(n).reshape(self.shape)
            rows, cols, vals = [idx.ravel()], [idx.ravel()], [op.d0.ravel()]
            for d, shift in ((op.sp, (-1, 0)), (op.sm, (1, 0)), (op.cp, (0, -1)),
                             (op.cm, (0, 1))):
                keep = d != 0.0
                rows.append(idx[keep])
                cols.append(np.roll(idx, shift, axis=(0, 1))[keep])
                vals.append(d[keep])
            a = sp.csc_matrix((np.concatenate(vals),
                               (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
            self._lu = spla.splu(a)
            self._band = None
            return
        kl = ku = n_c
        ab = np.zeros((2 * kl + ku + 1, n), order='F')
        mid = kl + ku
        # A[m, m + k] sits at ab[mid - k, m + k].
        ab[mid, :] = op.d0.ravel()
        ab[mid - n_c, n_c:] += op.sp.ravel()[:-n_c]
        ab[mid + n_c, :-n_c] += op.sm.ravel()[n_c:]
        if n_c > 1:
            ab[mid - 1, 1:] += op.cp.ravel()[:-1]
            ab[mid + 1, :-1] += op.cm.ravel()[1:]
        lu, piv, info = lapack.dgbtrf(ab, kl, ku)
        if info > 0:
            raise np.linalg.LinAlgError(f'singular Reynolds matrix (pivot {info})')
        self._band = (lu, piv, kl, ku)

    def solve(self, b):
        """Solve for a node array b (n_s, n_c) or a stack (k, n_s, n_c); same shape back."""
        stack = b.ndim == 3
        rhs = b.reshape(b.shape[0], -1).T if stack else b.ravel()
        if self._band is not None:
            lu, piv, kl, ku = self._band
            x, _ = lapack.dgbtrs(lu, kl, ku, rhs, piv)
        else:
            x = self._lu.solve(rhs)
        return x.T.reshape(b.shape) if stack else x.reshape(b.shape)


class Problem:
    """
    One Reynolds problem at one time level: film, viscosity, speed, boundaries, history.

    Unknowns at every free node: the gauge pressure p (scaled by p_scale) and
    the fill fraction theta. `residual` is the mass balance of each cell;
    complementarity p >= 0, theta <= 1, p (1 - theta) = 0 closes the system.
    """

    def __init__(self, grid, h_m, mu_pa_s, u_m_s, *, p_imposed_pa=0.0, r_hist_m=0.0,
                 storage_per_s=0.0, a0=1.0):
        self.grid = grid
        self.h = np.maximum(np.asarray(h_m, dtype=float), H_FLOOR_M)
        self.u = float(u_m_s)
        self.storage_per_s = float(storage_per_s)
        self.a0 = float(a0)
        shape = self.h.shape
        self.p_imposed = np.broadcast_to(np.asarray(p_imposed_pa, dtype=float), shape)
        self.r_hist = np.broadcast_to(np.asarray(r_hist_m, dtype=float), shape)
        self.free = ~grid.dirichlet
        mu = np.broadcast_to(np.asarray(mu_pa_s, dtype=float), shape)
        # Cube of the face film (not the mean of cubes): second order, exact for linear h.
        self.h_face = grid.s_face_mean(self.h)
        self.g_s = self.h_face ** 3 / (12.0 * grid.s_face_mean(mu)) * grid.w_c[None, :] / grid.ds
        if grid.n_c > 1:
            # Face viscosity: the arithmetic mean, the series resistance of the two half
            # cells (as on the s faces), so a step in viscosity on a face is exact.
            self.g_c = (grid.c_face_mean(self.h ** 3) / (12.0 * grid.c_face_mean(mu))
                        * grid.w_s[:, None] / grid.dc)
        else:
            self.g_c = np.zeros((grid.n_s, 0))
        # Signed Couette flux of a full face [m^3/s]: u/2 * h_face * width.
        self.couette = 0.5 * self.u * grid.w_c[None, :] * self.h_face
        self.store = self.storage_per_s * self.a0 * grid.area * self.h
        g_ref = float(np.mean(self.g_s))
        flux_scale = float(np.mean(np.abs(self.couette))) + float(np.mean(self.store))
        # Pressure scale that makes pressure and fill columns of the matrix comparable.
        self.p_scale = (flux_scale / g_ref if flux_scale > 0
                        else max(float(np.max(self.p_imposed)), 1.0))
        self.jac_p = self._pressure_operator()
        self.jac_theta = self._fill_operator()

    def _upwind(self, a):
        """Values of a node array at the upwind node of each s face."""
        grid = self.grid
        if self.u >= 0:
            return a if grid.periodic_s else a[:-1]
        return np.roll(a, -1, axis=0) if grid.periodic_s else a[1:]

    def _pressure_operator(self):
        """d(residual)/d(p / p_scale): the Poiseuille stencil."""
        grid, op = self.grid, Diagonals(self.grid)
        g_s = self.g_s * self.p_scale
        if grid.periodic_s:
            op.d0 += g_s + np.roll(g_s, 1, axis=0)
            op.sp -= g_s
            op.sm -= np.roll(g_s, 1, axis=0)
        else:
            op.d0[:-1] += g_s
            op.d0[1:] += g_s
            op.sp[:-1] -= g_s
            op.sm[1:] -= g_s
        if grid.n_c > 1:
            g_c = self.g_c * self.p_scale
            op.d0[:, :-1] += g_c
            op.d0[:, 1:] += g_c
            op.cp[:, :-1] -= g_c
            op.cm[:, 1:] -= g_c
        return op

    def _fill_operator(self):
        """d(residual)/d(theta): storage and the upwind Couette outflow."""
        grid, op = self.grid, Diagonals(self.grid)
        op.d0 += self.store
        cf = np.abs(self.couette)
        if self.u > 0:     # face f carries theta_f from node f to f + 1
            if grid.periodic_s:
                op.d0 += cf
                op.sm -= np.roll(cf, 1, axis=0)
            else:
                op.d0[:-1] += cf
                op.sm[1:] -= cf
        elif self.u < 0:   # face f carries theta_(f+1) from node f + 1 to f
            if grid.periodic_s:
                op.d0 += np.roll(cf, 1, axis=0)
                op.sp -= cf
            else:
                op.d0[1:] += cf
                op.sp[:-1] -= cf
        return op

    def s_flux(self, p, theta):
        """Volume flux through each s face [m^3/s] (total over the face width)."""
        grid = self.grid
        dp = (np.roll(p, -1, axis=0) - p) if grid.periodic_s else (p[1:] - p[:-1])
        return -self.g_s * dp + self.couette * self._upwind(theta)


class SetSystem:
    """
    The linear system of one active set: J_S z = b_S, factorised.

    Unknowns z: p / p_scale at active nodes, the fill fraction at cavitated
    nodes. For a fixed set the equations are linear in z. (The stepper's
    superposition uses the solution's derivative with the film at a set: the
    land kernel's tangent, checked against differences of these solutions.)
    """

    def __init__(self, problem, cavitated):
        self.problem = problem
        free = problem.free
        self.cavitated = cavitated & free
        self.active = free & ~cavitated
        op = problem.jac_p.column_combination(problem.jac_theta, self.active.astype(float),
                                              self.cavitated.astype(float))
        fixed = ~free
        op.sp[fixed] = op.sm[fixed] = op.cp[fixed] = op.cm[fixed] = 0.0
        op.d0[fixed] = 1.0
        p_fixed = np.where(free, 0.0, problem.p_imposed) / problem.p_scale
        theta_fixed = np.where(self.cavitated, 0.0, 1.0)
        b = -(problem.jac_p.matvec(p_fixed) + problem.jac_theta.matvec(theta_fixed)
              - problem.storage_per_s * problem.grid.area * problem.r_hist)
        self.b = np.where(free, b, 0.0)
        self.factors = op.factor()

    def fields(self, z):
        """Gauge pressure [Pa] and fill fraction from the unknowns."""
        pr = self.problem
        p = np.where(self.active, z * pr.p_scale, np.where(pr.free, 0.0, pr.p_imposed))
        theta = np.where(self.cavitated, z, 1.0)
        return p, theta


def violations(free, cavitated, p, theta, tol=1e-9):
    """Nodes that break complementarity: (active with p < 0, cavitated with theta > 1)."""
    p_tol = tol * max(float(np.max(np.abs(p))), 1.0)
    return free & ~cavitated & (p < -p_tol), cavitated & (theta > 1.0 + tol)


def switch(cavitated, to_cav, to_act, p=None, theta=None):
    """Return the switched set: all violators (block pivot) or, given p and theta, the worst."""
    new = cavitated.copy()
    if p is None:
        new[to_cav] = True
        new[to_act] = False
        return new
    if to_cav.any():
        new.flat[int(np.argmax(np.where(to_cav, -p, 0.0)))] = True
    if to_act.any():
        new.flat[int(np.argmax(np.where(to_act, theta, 0.0)))] = False
    return new


class ActiveSet:
    """Block-pivoting updates of the cavitated set, with single pivots when a set repeats."""

    def __init__(self, problem, cavitated=None, tol=1e-9):
        shape = problem.h.shape
        self.free = problem.free
        self.cavitated = (np.zeros(shape, dtype=bool) if cavitated is None
                          else cavitated & problem.free)
        self.tol = tol
        self._seen = set()

    def forget_cycles(self):
        """Start afresh: sets seen before no longer count as a cycle."""
        self._seen = set()

    def update(self, p, theta):
        """Switch the nodes that violate p >= 0 or theta <= 1; return how many switched."""
        to_cav, to_act = violations(self.free, self.cavitated, p, theta, self.tol)
        n = int(to_cav.sum() + to_act.sum())
        if n == 0:
            return 0
        new = switch(self.cavitated, to_cav, to_act)
        key = new.tobytes()
        if key in self._seen:   # a cycle: switch only the worst violator of each kind
            new = switch(self.cavitated, to_cav, to_act, p, theta)
        self._seen.add(key)
        self.cavitated = new
        return n


def solve_problem(problem, cavitated=None, cavitation=True, max_iterations=500):
    """
    Solve one problem by active-set iteration from a starting set.

    Returns (p [Pa, gauge], theta, cavitated, iterations, converged). Within one
    set the system is linear, so the iteration ends with that set's exact solution.
    """
    sets = ActiveSet(problem, cavitated if cavitation else None)
    for it in range(1, max_iterations + 1):
        system = SetSystem(problem, sets.cavitated)
        p, theta = system.fields(system.factors.solve(system.b))
        if not cavitation or sets.update(p, theta) == 0:
            return p, theta, system.cavitated, it, True
    return p, np.clip(theta, 0.0, 1.0), system.cavitated, max_iterations, False


@dataclass
class ReynoldsSolution:
    """Pressure [Pa], fill fraction [-] and flux per unit width in x [m^2/s] of a solve."""

    p: np.ndarray
    fill: np.ndarray
    flux_x: np.ndarray
    iterations: int
    converged: bool


def _generic_problem(h, dx, dy, mu, u, p_x0, p_x1, p_y0, p_y1, periodic_x, p_cav):
    """Map the public (ny, nx) x-sliding problem onto the internal (n_s, n_c) grid."""
    h = np.asarray(h, dtype=float)
    if h.ndim != 2:
        raise ValueError(f'h must be a 2-D (ny, nx) array, got shape {h.shape}')
    if not np.all(np.isfinite(h)) or np.any(h <= 0):
        raise ValueError('h must be finite and > 0 everywhere [m]')
    ny, nx = h.shape
    grid = ReynoldsGrid(nx, ny, dx, dy, periodic_s=periodic_x,
                        c_lo=NEUMANN if p_y0 is None else DIRICHLET,
                        c_hi=NEUMANN if p_y1 is None else DIRICHLET)
    p_imp = np.zeros((nx, ny))
    if not periodic_x:
        p_imp[0, :] = p_x0 - p_cav
        p_imp[-1, :] = p_x1 - p_cav
    if p_y0 is not None:
        p_imp[:, 0] = p_y0 - p_cav
    if p_y1 is not None:
        p_imp[:, -1] = p_y1 - p_cav
    if np.any(p_imp[grid.dirichlet] < 0):
        raise ValueError('imposed pressures must be >= p_cav')
    mu_t = np.broadcast_to(np.asarray(mu, dtype=float), (ny, nx)).T
    return grid, h.T.copy(), mu_t, p_imp


def _package(problem, p, theta, cavitated, iterations, converged, p_cav):
    grid = problem.grid
    width = float(grid.w_c.sum())
    q = problem.s_flux(p, theta).sum(axis=1) / width
    if grid.periodic_s:
        q_nodes = 0.5 * (q + np.roll(q, 1))
    else:
        # Through the edges themselves: the face flux corrected by what the half cell stores.
        stored = (problem.storage_per_s * grid.area * (problem.a0 * theta * problem.h
                                                       - problem.r_hist)).sum(axis=1) / width
        q_nodes = np.empty(grid.n_s)
        q_nodes[0], q_nodes[-1] = q[0] + stored[0], q[-1] - stored[-1]
        q_nodes[1:-1] = 0.5 * (q[:-1] + q[1:])
    return ReynoldsSolution(p=(p + p_cav).T, fill=np.clip(theta, 0.0, 1.0).T, flux_x=q_nodes,
                            iterations=iterations, converged=converged)


def solve_steady(h, dx, dy, mu, u, *, p_x0, p_x1, p_y0=None, p_y1=None, periodic_x=False,
                 p_cav=0.0, cavitation=True):
    """
    Steady mass-conserving Reynolds solution on an (ny, nx) grid, x the sliding direction.

    One surface moves at u [m/s] in +x. Pressures p_x0, p_x1 are imposed on the
    first and last column (unless periodic_x), p_y0, p_y1 on the first and last
    row (None: zero normal gradient). Returns p [Pa], fill [-], flux_x [m^2/s].
    """
    grid, h_t, mu_t, p_imp = _generic_problem(h, dx, dy, mu, u, p_x0, p_x1, p_y0, p_y1,
                                              periodic_x, p_cav)
    problem = Problem(grid, h_t, mu_t, float(u), p_imposed_pa=p_imp)
    return _package(problem, *solve_problem(problem, cavitation=cavitation), p_cav=p_cav)


def solve_transient(h, h_old, fill_old, dt, dx, dy, mu, u, *, p_x0, p_x1, p_y0=None, p_y1=None,
                    periodic_x=False, p_cav=0.0, cavitation=True):
    """
    One backward-Euler step of the mass-conserving equation from (h_old, fill_old) to h.

    Same grid, boundaries and return value as solve_steady; the oil content
    fill * h is the transported quantity, so dh/dt = (h - h_old) / dt where full.
    """
    if not dt > 0:
        raise ValueError(f'dt = {dt}: must be > 0 [s]')
    grid, h_t, mu_t, p_imp = _generic_problem(h, dx, dy, mu, u, p_x0, p_x1, p_y0, p_y1,
                                              periodic_x, p_cav)
    r_old = (np.asarray(fill_old, dtype=float) * np.asarray(h_old, dtype=float)).T
    problem = Problem(grid, h_t, mu_t, float(u), p_imposed_pa=p_imp, r_hist_m=r_old,
                      storage_per_s=1.0 / dt)
    return _package(problem, *solve_problem(problem, cavitation=cavitation), p_cav=p_cav)
