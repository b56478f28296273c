"""
Compiled solve of the skirt's lands: the discretisation of core/reynolds.py in one numba call.

The stepper solves both lands many times per crank step; in Python the
assembly, the active-set loop and the superposition solves cost far more
than the arithmetic. This kernel does the same arithmetic as
`reynolds.Problem`, `SetSystem` and `ActiveSet` (the equality is a test) for
the skirt's case: sliding along axis 0 with p = 0 imposed on its two end rows,
a Dirichlet or Neumann c edge per land, a viscosity per node (faces: the mean of
their two nodes' viscosities, as reynolds.Problem).

The band LU does not pivot: every column of the matrix is either a Poiseuille
column (diagonal = sum of the conductances, off-diagonals their negatives) or
a fill column (diagonal = storage + outflow, one negative off-diagonal), so
it is column diagonally dominant and elimination without pivoting is stable.
"""

from collections import namedtuple

from numba import njit, uint64
import numpy as np

from skirt_ros.core.flow_factors import across_factor, along_factor, apply_flow_factors
from skirt_ros.core.flow_factors import couette_slope, FLOW_KIND, NONE
from skirt_ros.core.flow_factors import NO_FLOW_FACTORS
from skirt_ros.core.reynolds import H_FLOOR_M

# Status codes of solve_lands. UNSETTLED: the active set still switched nodes after
# MAX_SET_ITERATIONS, so the fields are not complementary (never taken as a solution).
OK = 0
SINGULAR = 1
UNSETTLED = 2

# Complementarity tolerance of the active set (reynolds.ActiveSet's default).
SET_TOLERANCE = 1e-9
MAX_SET_ITERATIONS = 200


# Scratch arrays of one land solve, made once per substep_kernel.advance call (one crank
# step, or one try of it) and reused by every land solve in it: a step does ~3 exact
# solves of 2 lands, each needing ~20 arrays.
LandWork = namedtuple('LandWork', [
    'h', 'mu', 'dmu', 'r_hist', 'hh', 'w_s', 'w_c', 'free', 'g_s', 'couette', 'g_c', 'store',
    'slope_s', 'slope_c', 'coef', 'seen', 'n_seen', 'ab', 'rhs', 'z0', 'active', 'solved', 'zg',
    'p', 'theta', 'bb'])


@njit(cache=True, nogil=True, error_model='numpy')
def land_work(n_s, n_c, n_x):
    """Scratch for land solves on n_s x n_c nodes per land with n_x unknown films."""
    n = (n_s - 2) * n_c
    grid = (n_s, n_c)
    return LandWork(
        np.empty(grid), np.empty(grid), np.empty(grid), np.empty(grid), np.empty(grid),
        np.empty(n_s), np.empty(n_c), np.empty(grid, dtype=np.bool_),
        np.empty((n_s - 1, n_c)), np.empty((n_s - 1, n_c)), np.zeros((n_s, max(n_c - 1, 0))),
        np.empty(grid), np.empty((2, n_s - 1, n_c)), np.zeros((2, n_s, max(n_c - 1, 0))),
        np.empty((5, n_s, n_c)),
        np.empty((4, n_s, n_c), dtype=np.bool_), np.zeros(1, dtype=np.int64),
        np.empty(n * (2 * n_c + 1)), np.empty(n), np.empty(grid),
        np.empty(grid, dtype=np.bool_), np.empty(grid, dtype=np.bool_),
        np.empty(grid), np.empty(grid), np.empty(grid), np.empty(n * n_x))


# Bandwidths with a compiled version of their own (inner loops of constant length, about
# 2x faster); others run the generic loops. A land of n_c nodes has bandwidth n_c - 1.
_W4, _W5, _W6, _W7 = (0,) * 4, (0,) * 5, (0,) * 6, (0,) * 7
_W9, _W11, _W15, _W19 = (0,) * 9, (0,) * 11, (0,) * 15, (0,) * 19


@njit(cache=True, nogil=True, error_model='numpy')
def _factor(ab, bw):
    """_band_factor with the bandwidth as a compile-time constant where one is compiled."""
    if bw == 7:
        return _band_factor(ab, _W7)
    if bw == 9:
        return _band_factor(ab, _W9)
    if bw == 15:
        return _band_factor(ab, _W15)
    if bw == 19:
        return _band_factor(ab, _W19)
    if bw == 4:
        return _band_factor(ab, _W4)
    if bw == 5:
        return _band_factor(ab, _W5)
    if bw == 6:
        return _band_factor(ab, _W6)
    if bw == 11:
        return _band_factor(ab, _W11)
    return _band_factor(ab, np.zeros(bw))


@njit(cache=True, nogil=True, error_model='numpy')
def _solve(ab, bw, b):
    """_band_solve with the bandwidth as a compile-time constant where one is compiled."""
    if bw == 7:
        _band_solve(ab, _W7, b)
    elif bw == 9:
        _band_solve(ab, _W9, b)
    elif bw == 15:
        _band_solve(ab, _W15, b)
    elif bw == 19:
        _band_solve(ab, _W19, b)
    elif bw == 4:
        _band_solve(ab, _W4, b)
    elif bw == 5:
        _band_solve(ab, _W5, b)
    elif bw == 6:
        _band_solve(ab, _W6, b)
    elif bw == 11:
        _band_solve(ab, _W11, b)
    else:
        _band_solve(ab, np.zeros(bw), b)


@njit(cache=True, fastmath=True, nogil=True, error_model='numpy')
def _band_factor(ab, width):
    """
    LU of a band matrix in place, no pivoting; ab[m, k] holds A[m, m + k - bw].

    bw = len(width): a tuple makes it a compile-time constant, an array does not.
    The diagonal is left holding 1 / U[m, m], so that _band_solve multiplies.
    Offsets are unsigned: numba then drops its negative-index check, and the
    row update vectorizes (twice as fast).
    """
    bw = len(width)
    n = ab.shape[0]
    w = 2 * bw + 1
    flat = ab.reshape(n * w)
    ubw, step = uint64(bw), uint64(w - 1)    # step: from A[m, c] to A[m + 1, c]
    one = uint64(1)
    for k in range(n):
        diag = uint64(k) * uint64(w) + ubw
        piv = flat[diag]
        if piv == 0.0 or not np.isfinite(piv):
            return False
        inv = 1.0 / piv
        flat[diag] = inv
        top = diag + one
        if k < n - bw:      # the full band: loops of constant length
            for d in range(1, bw + 1):
                row = diag + uint64(d) * step    # A[k + d, k]
                l_ik = flat[row] * inv
                flat[row] = l_ik
                for t in range(bw):
                    flat[row + one + uint64(t)] -= l_ik * flat[top + uint64(t)]
        else:
            lim = n - 1 - k
            for d in range(1, lim + 1):
                row = diag + uint64(d) * step
                l_ik = flat[row] * inv
                flat[row] = l_ik
                for t in range(lim):
                    flat[row + one + uint64(t)] -= l_ik * flat[top + uint64(t)]
    return True


@njit(cache=True, fastmath=True, nogil=True, error_model='numpy')
def _band_solve(ab, width, b):
    """
    Solve L U x = b in place with the factors of _band_factor.

    Column by column (each solved unknown updates the next bw): the chain from one
    unknown to the next is then one multiply-add, not a dot product and a division.
    """
    bw = len(width)
    n = ab.shape[0]
    w = 2 * bw + 1
    flat = ab.reshape(n * w)
    ubw, step = uint64(bw), uint64(w - 1)
    for i in range(n):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        b_i = b[ui]
        if i < n - bw:  # a full column of L: a loop of constant length
            for d in range(1, bw + 1):
                b[ui + uint64(d)] -= flat[diag + uint64(d) * step] * b_i     # L[i + d, i]
        else:
            for d in range(1, n - i):
                b[ui + uint64(d)] -= flat[diag + uint64(d) * step] * b_i
    for i in range(n - 1, -1, -1):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        x_i = b[ui] * flat[diag]
        b[ui] = x_i
        if i >= bw:
            for d in range(1, bw + 1):
                b[ui - uint64(d)] -= flat[diag - uint64(d) * step] * x_i     # U[i - d, i]
        else:
            for d in range(1, i + 1):
                b[ui - uint64(d)] -= flat[diag - uint64(d) * step] * x_i


# Below this many right-hand sides a column-by-column solve is faster than the block one
# (benchmarks/bench_band_lu.py --rhs 2: 4.1 against 6.7 us), except two columns, which
# _band_solve_pair solves in one sweep; the results are the same.
BLOCK_MIN_RHS = 4


@njit(cache=True, nogil=True, error_model='numpy')
def _solve_block(ab, bw, bb, column):
    """
    Solve for every column of bb (n, n_rhs) in place; column: scratch of length n.

    _band_solve_block with the bandwidth as a compile-time constant where one is
    compiled; one _band_solve per column when there are few columns, except two (the
    rigid skirt's rates), which _band_solve_pair takes in one sweep.
    """
    if bb.shape[1] < BLOCK_MIN_RHS and bb.shape[1] != 2:
        for r in range(bb.shape[1]):
            column[:] = bb[:, r]
            _solve(ab, bw, column)
            bb[:, r] = column
    elif bw == 7:
        _band_solve_block(ab, _W7, bb)
    elif bw == 9:
        _band_solve_block(ab, _W9, bb)
    elif bw == 15:
        _band_solve_block(ab, _W15, bb)
    elif bw == 19:
        _band_solve_block(ab, _W19, bb)
    elif bw == 4:
        _band_solve_block(ab, _W4, bb)
    elif bw == 5:
        _band_solve_block(ab, _W5, bb)
    elif bw == 6:
        _band_solve_block(ab, _W6, bb)
    elif bw == 11:
        _band_solve_block(ab, _W11, bb)
    else:
        _band_solve_block(ab, np.zeros(bw), bb)


@njit(cache=True, fastmath=True, nogil=True, error_model='numpy')
def _band_solve_block(ab, width, bb):
    """
    Solve L U X = B in place for every column of bb (n, n_rhs), factors of _band_factor.

    The same updates as _band_solve, in the same order for each column, with the
    columns innermost: each factor entry is loaded once for all right-hand sides
    and the update of a row of B vectorizes (the elastic step has 2 + modes of them).
    """
    if bb.shape[1] == 2:
        _band_solve_pair(ab, width, bb)
        return
    bw = len(width)
    n = ab.shape[0]
    n_rhs = bb.shape[1]
    w = 2 * bw + 1
    flat = ab.reshape(n * w)
    x = bb.reshape(n * n_rhs)
    ubw, step, ur = uint64(bw), uint64(w - 1), uint64(n_rhs)
    for i in range(n):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        src = ui * ur
        last = min(bw, n - 1 - i)
        for d in range(1, last + 1):
            l_di = flat[diag + uint64(d) * step]     # L[i + d, i]
            dst = (ui + uint64(d)) * ur
            for r in range(n_rhs):
                x[dst + uint64(r)] -= l_di * x[src + uint64(r)]
    for i in range(n - 1, -1, -1):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        inv = flat[diag]
        src = ui * ur
        for r in range(n_rhs):
            x[src + uint64(r)] *= inv
        last = min(bw, i)
        for d in range(1, last + 1):
            u_id = flat[diag - uint64(d) * step]     # U[i - d, i]
            dst = (ui - uint64(d)) * ur
            for r in range(n_rhs):
                x[dst + uint64(r)] -= u_id * x[src + uint64(r)]


@njit(cache=True, fastmath=True, nogil=True, error_model='numpy')
def _band_solve_pair(ab, width, bb):
    """
    _band_solve of both columns of bb (n, 2) in one sweep: each factor entry loaded once.

    Each column gets _band_solve's updates in its order (the same numbers); 3.2 against
    4.9 us for two _band_solve calls on one land of the default grid.
    """
    bw = len(width)
    n = ab.shape[0]
    w = 2 * bw + 1
    flat = ab.reshape(n * w)
    x = bb.reshape(n * 2)
    ubw, step = uint64(bw), uint64(w - 1)
    two, one = uint64(2), uint64(1)
    for i in range(n):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        b_0, b_1 = x[ui * two], x[ui * two + one]
        last = bw if i < n - bw else n - 1 - i   # a full column: a loop of constant length
        for d in range(1, last + 1):
            l_di = flat[diag + uint64(d) * step]     # L[i + d, i]
            dst = (ui + uint64(d)) * two
            x[dst] -= l_di * b_0
            x[dst + one] -= l_di * b_1
    for i in range(n - 1, -1, -1):
        ui = uint64(i)
        diag = ui * uint64(w) + ubw
        x_0, x_1 = x[ui * two] * flat[diag], x[ui * two + one] * flat[diag]
        x[ui * two], x[ui * two + one] = x_0, x_1
        for d in range(1, (bw if i >= bw else i) + 1):
            u_id = flat[diag - uint64(d) * step]     # U[i - d, i]
            dst = (ui - uint64(d)) * two
            x[dst] -= u_id * x_0
            x[dst + one] -= u_id * x_1


@njit(cache=True, nogil=True, error_model='numpy')
def _fields(z, active, cav, p_scale, p_out, theta_out):
    """Gauge pressure and fill of a land from the set's unknowns z."""
    n_s, n_c = active.shape
    for i in range(n_s):
        for j in range(n_c):
            p_out[i, j] = z[i, j] * p_scale if active[i, j] else 0.0
            theta_out[i, j] = z[i, j] if cav[i, j] else 1.0


@njit(cache=True, nogil=True, error_model='numpy')
def _update_set(free, cav, p, theta, seen, n_seen):
    """
    Switch the nodes that violate p >= 0 or theta <= 1 (block pivot); return the count.

    When the block-switched set was seen before (a cycle), only the worst
    violator of each kind switches (Murty). seen holds the block-switched sets
    (the first n_seen[0]); it is returned, grown when full.
    """
    n_s, n_c = free.shape
    p_max = 1.0
    for i in range(n_s):
        for j in range(n_c):
            p_max = max(p_max, abs(p[i, j]))
    p_tol = SET_TOLERANCE * p_max
    if n_seen[0] == seen.shape[0]:
        grown = np.empty((2 * seen.shape[0], n_s, n_c), dtype=np.bool_)
        grown[:n_seen[0]] = seen
        seen = grown
    new = seen[n_seen[0]]   # the block-switched set, kept in seen only if it is counted
    new[:, :] = cav
    count = 0
    worst_cav, worst_act = -1, -1
    best_cav, best_act = 0.0, 0.0
    for i in range(n_s):
        for j in range(n_c):
            m = i * n_c + j
            if free[i, j] and not cav[i, j] and p[i, j] < -p_tol:
                new[i, j] = True
                count += 1
                if worst_cav < 0 or -p[i, j] > best_cav:
                    worst_cav, best_cav = m, -p[i, j]
            elif cav[i, j] and theta[i, j] > 1.0 + SET_TOLERANCE:
                new[i, j] = False
                count += 1
                if worst_act < 0 or theta[i, j] > best_act:
                    worst_act, best_act = m, theta[i, j]
    if count == 0:
        return 0, seen
    repeated = False
    for k in range(n_seen[0]):
        same = True
        for i in range(n_s):
            for j in range(n_c):
                if seen[k, i, j] != new[i, j]:
                    same = False
                    break
            if not same:
                break
        if same:
            repeated = True
            break
    n_seen[0] += 1
    if repeated:    # only the worst violator of each kind switches
        if worst_cav >= 0:
            cav[worst_cav // n_c, worst_cav % n_c] = True
        if worst_act >= 0:
            cav[worst_act // n_c, worst_act % n_c] = False
    else:
        cav[:, :] = new
    return count, seen


@njit(cache=True, nogil=True, error_model='numpy')
def mark_free(free, dir_lo, dir_hi):
    """
    Mark a land's free nodes in free (n_s, n_c); return its free columns j0:j1.

    p = 0 is imposed on the two end rows and on each c edge with a Dirichlet condition.
    """
    n_s, n_c = free.shape
    j0 = 1 if (dir_lo and n_c > 1) else 0
    j1 = n_c - 1 if (dir_hi and n_c > 1) else n_c
    free[:, :] = False
    free[1:n_s - 1, j0:j1] = True
    return j0, j1


@njit(cache=True, nogil=True, error_model='numpy')
def _solve_land(u, storage_per_s, bdf_coefficient, ds, dc, dir_lo, dir_hi, cav, guess,
                guess_z, guess_scale, guess_cav, dx, gt, z_out, solved_cav, work, flow):
    """
    One land: active-set solve at film h, then the solution's tangent per unit of each film.

    Only the free nodes are unknowns (imposed nodes hold p = 0, theta = 1, which
    enter the right-hand side), numbered c fastest: a band of width n_free_c. The
    land's film h, viscosity mu [Pa s], its slope dmu = d mu / d h and history r_hist
    are in work (h, mu, dmu, r_hist), its films in gt (n_s, n_c, n_x; films_by_land).
    The fields come back in work (p, theta), the solution in z_out[:, :, 0] and its
    derivative per unit of each film in z_out[:, :, 1:] at the solved set (pressure_
    derivatives turns it into dp/dx_j): the exact tangent, so superposition is a
    first-order Taylor step. flow: the flow factors (flow_factors.py).
    """
    h, mu, r_hist, p, theta = work.h, work.mu, work.r_hist, work.p, work.theta
    n_s, n_c = h.shape
    n_x = gt.shape[2]
    hh = work.hh
    for i in range(n_s):
        for j in range(n_c):
            hh[i, j] = max(h[i, j], H_FLOOR_M)
    w_s, w_c = work.w_s, work.w_c
    w_s[:] = ds
    w_s[0] = w_s[-1] = 0.5 * ds
    w_c[:] = dc
    if n_c > 1:
        w_c[0] = w_c[-1] = 0.5 * dc
    else:
        w_c[0] = 1.0
    free = work.free
    j0, j1 = mark_free(free, dir_lo, dir_hi)
    # Conductances, Couette fluxes of full faces and storage (reynolds.Problem). A face's
    # viscosity is the mean of its two nodes' (the series resistance of the half cells).
    g_s, couette, g_c, store = work.g_s, work.couette, work.g_c, work.store
    sum_g, sum_cf, sum_store = 0.0, 0.0, 0.0
    for i in range(n_s - 1):
        for j in range(n_c):
            hf = 0.5 * (hh[i, j] + hh[i + 1, j])
            mu_f = 0.5 * (mu[i, j] + mu[i + 1, j])
            g_s[i, j] = hf * hf * hf / (12.0 * mu_f) * w_c[j] / ds
            couette[i, j] = 0.5 * u * w_c[j] * hf
            sum_g += g_s[i, j]
            sum_cf += abs(couette[i, j])
    for i in range(n_s):
        for j in range(n_c - 1):
            cubes = hh[i, j] * hh[i, j] * hh[i, j] + hh[i, j + 1] * hh[i, j + 1] * hh[i, j + 1]
            mu_f = 0.5 * (mu[i, j] + mu[i, j + 1])
            g_c[i, j] = 0.5 * cubes / (12.0 * mu_f) * w_s[i] / dc
        for j in range(n_c):
            store[i, j] = storage_per_s * bdf_coefficient * w_s[i] * w_c[j] * hh[i, j]
            sum_store += store[i, j]
    flux_scale = sum_cf / ((n_s - 1) * n_c) + sum_store / (n_s * n_c)
    p_scale = flux_scale / (sum_g / ((n_s - 1) * n_c)) if flux_scale > 0 else 1.0
    apply_flow_factors(hh, w_c, u, flow, g_s, g_c, couette)  # after the scale: none = as before
    _conductance_slopes(h, hh, mu, work.dmu, flow, work.slope_s, work.slope_c)
    # Set guess: the guess's fields moved by dx, if the guess was solved on this set.
    seen = work.seen   # the first n_seen[0] are used
    n_seen = work.n_seen
    n_seen[0] = 0
    for i in range(n_s):
        for j in range(n_c):
            cav[i, j] = cav[i, j] and free[i, j]
    if guess:
        same = True
        for i in range(n_s):
            for j in range(n_c):
                if guess_cav[i, j] != cav[i, j]:
                    same = False
        if same:
            zg, active = work.zg, work.active
            finite = True
            for i in range(n_s):
                for j in range(n_c):
                    z_ij = guess_z[i, j, 0]
                    for k in range(n_x):
                        z_ij += dx[k] * guess_z[i, j, k + 1]
                    zg[i, j] = z_ij
                    active[i, j] = free[i, j] and not guess_cav[i, j]
                    finite = finite and np.isfinite(z_ij)
            _fields(zg, active, guess_cav, guess_scale, p, theta)
            if finite:
                seen = _update_set(free, cav, p, theta, seen, n_seen)[1]
                n_seen[0] = 0
    nf_c = j1 - j0
    n = (n_s - 2) * nf_c
    ab = work.ab[:n * (2 * nf_c + 1)].reshape((n, 2 * nf_c + 1))
    rhs = work.rhs[:n]
    z0, active, solved = work.z0, work.active, work.solved
    n_factor = 0
    settled = False
    for _ in range(MAX_SET_ITERATIONS):
        n_factor += 1
        solved[:, :] = cav
        for i in range(n_s):
            for j in range(n_c):
                active[i, j] = free[i, j] and not solved[i, j]
        _assemble(ab, rhs, g_s, g_c, couette, store, r_hist, storage_per_s, u, p_scale, active,
                  solved, w_s, w_c, j0, j1)
        if not _factor(ab, nf_c):
            return SINGULAR, p_scale, n_factor
        _solve(ab, nf_c, rhs)
        _scatter(rhs, z0, j0, j1)
        _fields(z0, active, solved, p_scale, p, theta)
        count, seen = _update_set(free, cav, p, theta, seen, n_seen)
        if count == 0:
            settled = True
            break
    if not settled:
        return UNSETTLED, p_scale, n_factor
    for i in range(n_s):
        for j in range(n_c):
            z_out[i, j, 0] = z0[i, j]
    solved_cav[:, :] = solved
    # Derivative of the solution per unit of each film g_j at this set (superposition),
    # all films in one block solve: the matrix is that of the set, the right-hand sides
    # the change of the fluxes and storage with the film at the solution z0.
    bb = work.bb[:n * n_x]      # (n, n_x) flat, film index fastest
    _outflow_slopes(p, g_s, g_c, work.slope_s, work.slope_c, j0, j1, work.coef)
    _film_rhs_block(gt, bb, u, storage_per_s, bdf_coefficient, w_s, w_c, j0, j1, hh, flow, theta,
                    work.coef)
    _solve_block(ab, nf_c, bb.reshape((n, n_x)), rhs)
    _spread_block(bb, z_out, j0, j1)
    return OK, p_scale, n_factor


@njit(cache=True, nogil=True, error_model='numpy')
def _film_rhs_block(gt, bb, u, storage_per_s, bdf_coefficient, w_s, w_c, j0, j1, hh, flow,
                    fill, coef):
    """
    Right-hand sides of the solution's derivative per unit of each film g_j into bb (n, n_x).

    The change of free cell (i, j)'s balance at the set's solution (fill fraction fill):
    of the Couette flux through faces i - 1 and i (times the upwind node's fill), of its
    storage (times its fill), and of the Poiseuille outflow through its four faces (coef,
    from the solution's pressure: _outflow_slopes). gt (n_s, n_c, n_x) holds the films
    with the film index fastest; offsets are unsigned so the loops over the films
    vectorize. With flow factors a face's Couette flux per unit film is times its
    couette_slope (the shear flow's change with the film, hh).
    """
    n_s, n_c, n_x = gt.shape
    nf_c = j1 - j0
    gf = gt.reshape(n_s * n_c * n_x)
    ux, row = uint64(n_x), uint64(n_c * n_x)
    for i in range(1, n_s - 1):
        up_lo = i - 1 if u >= 0 else i       # upwind node of face i - 1, then of face i
        up_hi = i if u >= 0 else i + 1
        for j in range(j0, j1):
            dst = uint64((i - 1) * nf_c + j - j0) * ux
            mid = uint64(i * n_c + j) * ux
            lo, hi = mid - row, mid + row
            # The Poiseuille outflow's change per unit film of the cell and of its neighbours
            # below, above, left, right along c (a missing one: 0, read at mid).
            d_m, d_lo, d_hi = coef[0, i, j], coef[1, i, j], coef[2, i, j]
            d_left, d_right = coef[3, i, j], coef[4, i, j]
            left = mid - ux if j > 0 else mid
            right = mid + ux if j < n_c - 1 else mid
            cf = 0.5 * u * w_c[j] * 0.5
            full_lo = fill[up_lo, j]
            full_hi = fill[up_hi, j]
            if flow[FLOW_KIND] != NONE:
                full_lo *= couette_slope(hh[i - 1, j], hh[i, j], flow)
                full_hi *= couette_slope(hh[i, j], hh[i + 1, j], flow)
            st = storage_per_s * bdf_coefficient * w_s[i] * w_c[j] * fill[i, j]
            # Each term is linear in the films of the cell and its four neighbours: one
            # coefficient per node, then a loop over the films without branches.
            c_lo = cf * full_lo - d_lo
            c_m = cf * (full_lo - full_hi) - d_m - st
            c_hi = -cf * full_hi - d_hi
            for k in range(n_x):
                uk = uint64(k)
                bb[dst + uk] = (c_lo * gf[lo + uk] + c_m * gf[mid + uk] + c_hi * gf[hi + uk]
                                - d_left * gf[left + uk] - d_right * gf[right + uk])


@njit(cache=True, nogil=True, error_model='numpy')
def _outflow_slopes(p, g_s, g_c, slope_s, slope_c, j0, j1, coef):
    """
    Each free cell's Poiseuille outflow per unit film of itself and its neighbours, into coef.

    The outflow through a face is g (p_m - p_n); its change with the film of either node
    is that times the face's slope (_conductance_slopes). coef (5, n_s, n_c): the cell,
    the neighbours below and above along s, left and right along c (0 where none).
    """
    n_s, n_c = p.shape
    for i in range(1, n_s - 1):
        for j in range(j0, j1):
            p_m = p[i, j]
            out = g_s[i - 1, j] * (p_m - p[i - 1, j])
            d_lo, d_m = out * slope_s[0, i - 1, j], out * slope_s[1, i - 1, j]
            out = g_s[i, j] * (p_m - p[i + 1, j])
            d_m += out * slope_s[0, i, j]
            d_hi = out * slope_s[1, i, j]
            d_left, d_right = 0.0, 0.0
            if j > 0:
                out = g_c[i, j - 1] * (p_m - p[i, j - 1])
                d_left = out * slope_c[0, i, j - 1]
                d_m += out * slope_c[1, i, j - 1]
            if j < n_c - 1:
                out = g_c[i, j] * (p_m - p[i, j + 1])
                d_m += out * slope_c[0, i, j]
                d_right = out * slope_c[1, i, j]
            coef[0, i, j], coef[1, i, j], coef[2, i, j] = d_m, d_lo, d_hi
            coef[3, i, j], coef[4, i, j] = d_left, d_right


@njit(cache=True, nogil=True, error_model='numpy')
def _log_slope(h, flow, along):
    """Return d ln phi / d h of a face's pressure flow factor at film h (central difference)."""
    dh = 1e-6 * h
    if along:
        return (along_factor(h + dh, flow) - along_factor(h - dh, flow)) / (
            2.0 * dh * along_factor(h, flow))
    return (across_factor(h + dh, flow) - across_factor(h - dh, flow)) / (
        2.0 * dh * across_factor(h, flow))


@njit(cache=True, nogil=True, error_model='numpy')
def _conductance_slopes(h, hh, mu, dmu, flow, slope_s, slope_c):
    """
    Each face's d ln g / d h of its two nodes into slope_s (s faces), slope_c (c faces).

    [0] for the lower node (i, or j), [1] for the higher. g is h^3 / (12 mu) of the
    face (its mean film cubed along s, the mean of its nodes' cubes along c), with the
    face's mean viscosity (dmu: d mu / d h of each node) and the flow factor of its mean
    film. Below the film floor a node's conductance does not follow its film.
    """
    n_s, n_c = hh.shape
    factors = flow[FLOW_KIND] != NONE
    thinning = False
    for i in range(n_s):
        for j in range(n_c):
            thinning = thinning or dmu[i, j] != 0.0
    for i in range(n_s - 1):
        for j in range(n_c):
            hf = 0.5 * (hh[i, j] + hh[i + 1, j])
            a = b = 1.5 / hf + (0.5 * _log_slope(hf, flow, True) if factors else 0.0)
            if thinning:
                half_per_mu = 1.0 / (mu[i, j] + mu[i + 1, j])   # 0.5 / the face's viscosity
                a -= dmu[i, j] * half_per_mu
                b -= dmu[i + 1, j] * half_per_mu
            slope_s[0, i, j] = a if h[i, j] > H_FLOOR_M else 0.0
            slope_s[1, i, j] = b if h[i + 1, j] > H_FLOOR_M else 0.0
    for i in range(n_s):
        for j in range(n_c - 1):
            h_a, h_b = hh[i, j], hh[i, j + 1]
            per_cubes = 3.0 / (h_a * h_a * h_a + h_b * h_b * h_b)
            a, b = h_a * h_a * per_cubes, h_b * h_b * per_cubes
            if factors:
                common = 0.5 * _log_slope(0.5 * (h_a + h_b), flow, False)
                a += common
                b += common
            if thinning:
                half_per_mu = 1.0 / (mu[i, j] + mu[i, j + 1])
                a -= dmu[i, j] * half_per_mu
                b -= dmu[i, j + 1] * half_per_mu
            slope_c[0, i, j] = a if h[i, j] > H_FLOOR_M else 0.0
            slope_c[1, i, j] = b if h[i, j + 1] > H_FLOOR_M else 0.0


@njit(cache=True, nogil=True, error_model='numpy')
def _spread_block(bb, z_out, j0, j1):
    """Films' solutions bb (n, n_x) flat onto z_out[:, :, 1:] (0 at imposed nodes)."""
    n_s, n_c, n_z = z_out.shape
    n_x = n_z - 1
    nf_c = j1 - j0
    ux = uint64(n_x)
    for i in range(n_s):
        for j in range(n_c):
            if 0 < i < n_s - 1 and j0 <= j < j1:
                src = uint64((i - 1) * nf_c + j - j0) * ux
                for k in range(n_x):
                    z_out[i, j, k + 1] = bb[src + uint64(k)]
            else:
                for k in range(n_x):
                    z_out[i, j, k + 1] = 0.0


@njit(cache=True, nogil=True, error_model='numpy')
def _scatter(x, z, j0, j1):
    """Spread the free-node unknowns x onto the land's node array z (0 at imposed nodes)."""
    n_s = z.shape[0]
    nf_c = j1 - j0
    z[:, :] = 0.0
    for i in range(1, n_s - 1):
        for j in range(j0, j1):
            z[i, j] = x[(i - 1) * nf_c + j - j0]


@njit(cache=True, nogil=True, error_model='numpy')
def _assemble(ab, rhs, g_s, g_c, couette, store, r_hist, storage_per_s, u, p_scale, active, cav,
              w_s, w_c, j0, j1):
    """
    Band matrix and right-hand side of one set (reynolds.SetSystem) on the free nodes.

    Row m is the mass balance of free cell (i, j); the column of a neighbour
    takes its Poiseuille coefficient if it is active (unknown p / p_scale), its
    fill coefficient if cavitated (unknown theta); imposed neighbours (p = 0,
    theta = 1) and the full neighbours' theta = 1 go to the right-hand side.
    """
    n_s = active.shape[0]
    n_c = active.shape[1]
    bw = j1 - j0
    ab[:, :] = 0.0
    for i in range(1, n_s - 1):
        for j in range(j0, j1):
            m = (i - 1) * bw + j - j0
            b = storage_per_s * w_s[i] * w_c[j] * r_hist[i, j]
            # Poiseuille part: the four faces (the s ends are imposed rows, never free).
            gg_up = g_s[i, j] * p_scale
            gg_dn = g_s[i - 1, j] * p_scale
            diag_p = gg_up + gg_dn
            if active[i + 1, j]:
                ab[m, bw + bw] -= gg_up
            if active[i - 1, j]:
                ab[m, 0] -= gg_dn
            if j < n_c - 1:
                gg = g_c[i, j] * p_scale
                diag_p += gg
                if active[i, j + 1]:
                    ab[m, bw + 1] -= gg
            if j > 0:
                gg = g_c[i, j - 1] * p_scale
                diag_p += gg
                if active[i, j - 1]:
                    ab[m, bw - 1] -= gg
            # Fill part: storage and upwind Couette outflow on the diagonal, inflow off it.
            diag_t = store[i, j]
            if u > 0:
                diag_t += abs(couette[i, j])
                cf = abs(couette[i - 1, j])
                if cav[i - 1, j]:
                    ab[m, 0] -= cf
                else:
                    b += cf
            elif u < 0:
                diag_t += abs(couette[i - 1, j])
                cf = abs(couette[i, j])
                if cav[i + 1, j]:
                    ab[m, bw + bw] -= cf
                else:
                    b += cf
            if cav[i, j]:
                ab[m, bw] = diag_t
            else:
                ab[m, bw] = diag_p
                b -= diag_t
            rhs[m] = b


@njit(cache=True, nogil=True, error_model='numpy')
def films_by_land(dh_dx, lo, hi, out):
    """
    Copy films lo:hi of dh_dx (n_x, n_s, n_lands n_c) into out (n_lands, n_s, n_c, n_x).

    The film index fastest, as _film_rhs_block reads them. A sub-step's films do not
    change over its Newton trials, nor the mode shapes over a step, so the stepper
    copies the rates' films once per sub-step and the modes' once per step.
    """
    n_lands, n_s, n_c, _ = out.shape
    for k in range(n_lands):
        for i in range(n_s):
            for j in range(n_c):
                for m in range(lo, hi):
                    out[k, i, j, m] = dh_dx[m, i, k * n_c + j]


@njit(cache=True, nogil=True, error_model='numpy')
def _solve_lands(h, films, r_hist, mu, dmu, u, storage_per_s, bdf_coefficient, ds, dc,
                 dirichlet_c, cav, use_guess, guess_z, guess_scale, guess_cav, dx, work, flow):
    """
    Every land in one call: land k holds columns k n_c ... (k + 1) n_c - 1 of h, mu and dmu.

    films: the films per unit of each unknown by land (films_by_land); dmu: d mu / d h.
    """
    n_lands, n_s, n_c = cav.shape
    n_x = films.shape[3]
    p = np.empty(h.shape)
    theta = np.empty(h.shape)
    z = np.empty((n_lands, n_s, n_c, n_x + 1))    # node by node, the films fastest
    scales = np.empty(n_lands)
    solved = np.empty(cav.shape, dtype=np.bool_)
    n_factor = 0
    for k in range(n_lands):
        lo, hi = k * n_c, (k + 1) * n_c
        work.h[:, :] = h[:, lo:hi]
        work.mu[:, :] = mu[:, lo:hi]
        work.dmu[:, :] = dmu[:, lo:hi]
        work.r_hist[:, :] = r_hist[:, lo:hi]
        status, scales[k], n_k = _solve_land(
            u, storage_per_s, bdf_coefficient, ds, dc, dirichlet_c[k, 0], dirichlet_c[k, 1],
            cav[k], use_guess, guess_z[k], guess_scale[k], guess_cav[k], dx, films[k], z[k],
            solved[k], work, flow)
        n_factor += n_k
        if status != OK:
            return status, p, theta, z, scales, solved, n_factor
        p[:, lo:hi] = work.p
        theta[:, lo:hi] = work.theta
    return OK, p, theta, z, scales, solved, n_factor


def solve_lands(h, dh_dx, r_hist, mu, u, storage_per_s, bdf_coefficient, ds, dc, dirichlet_c, cav,
                guess, dx, flow=None, dmu=0.0):
    """
    Solve every land of the skirt at film h (n_s, n_lands * n_c); see _solve_land.

    mu: the viscosity [Pa s], per node (h's shape) or one value for all; dmu its
    change with the film d mu / d h [Pa s / m] (0: a Newtonian oil).
    cav (n_lands, n_s, n_c) is the cavitated set, updated in place. guess is
    None or (z, p_scale, solved sets) of a solve near h, moved by dx. flow: the
    flow_factors.kernel_flow_factors array (None: no flow factors).
    Returns (status, p, theta, dp, (z, p_scale, solved sets)).
    """
    n_lands, n_s, n_c = cav.shape
    use = guess is not None
    if not use:     # placeholders of the right types
        n_x = dh_dx.shape[0]
        guess = (np.zeros((n_lands, n_s, n_c, n_x + 1)), np.ones(n_lands), cav.copy())
        dx = np.zeros(n_x)
    mu_pa_s = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=float), h.shape))
    dmu_pa_s_m = np.ascontiguousarray(np.broadcast_to(np.asarray(dmu, dtype=float), h.shape))
    films = np.empty((n_lands, n_s, n_c, dh_dx.shape[0]))
    films_by_land(dh_dx, 0, dh_dx.shape[0], films)
    status, p, theta, z, scales, solved, _ = _solve_lands(
        h, films, r_hist, mu_pa_s, dmu_pa_s_m, float(u), float(storage_per_s),
        float(bdf_coefficient), float(ds), float(dc), dirichlet_c, cav, use, *guess,
        np.asarray(dx, dtype=float), land_work(n_s, n_c, dh_dx.shape[0]),
        NO_FLOW_FACTORS if flow is None else np.asarray(flow, dtype=float))
    if status != OK:
        return status, None, None, None, None
    free = np.zeros(cav.shape, dtype=np.bool_)
    for k in range(n_lands):
        mark_free(free[k], dirichlet_c[k, 0], dirichlet_c[k, 1])
    return OK, p, theta, pressure_derivatives(z, scales, solved, free), (z, scales, solved)


@njit(cache=True, nogil=True, error_model='numpy')
def pressure_derivatives(z, scales, solved, free):
    """
    Return dp/dx_j (n_x, n_s, n_lands * n_c) of the lands' superposition data [Pa per unit].

    The pressure's part of z[k, :, :, 1 + j] times the land's scale at its active (free, not
    cavitated) nodes, 0 elsewhere: the product _solve_land's films were scaled by.
    """
    n_lands, n_s, n_c, n_z = z.shape
    dp = np.zeros((n_z - 1, n_s, n_lands * n_c))
    for k in range(n_lands):
        scale = scales[k]
        for f in range(n_z - 1):
            for i in range(n_s):
                for j in range(n_c):
                    if free[k, i, j] and not solved[k, i, j]:
                        dp[f, i, k * n_c + j] = z[k, i, j, f + 1] * scale
    return dp
