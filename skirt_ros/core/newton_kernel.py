"""
The coupled Newton of one sub-step, compiled (docs/SOLVER.md, "The coupled step").

Unknowns x: the two eccentricity rates, then the elastic mode amplitudes. At
each trial both lands are solved exactly (land_kernel) and superposition gives
the Jacobian of eq. 1 and of the modal balance. A damped Newton with a trust
region and backtracking settles x; a step whose superposed fields keep the
cavitated sets and already settle the balance is taken without another land
solve (`solver.superposition_steps`). In Python this loop cost more than its
arithmetic, so all of it runs here; substep_kernel calls it once per sub-step.
"""

from collections import namedtuple

from numba import njit
import numpy as np

from skirt_ros.core.contact import contact_pressure
from skirt_ros.core.land_kernel import _solve_lands, OK, pressure_derivatives
from skirt_ros.core.rheology import film_viscosity, film_viscosity_slope
from skirt_ros.core.step_kernels import all_finite, all_positive, film_change_ratio, film_m
from skirt_ros.core.step_kernels import load_derivatives, pressure_loads, shear_sums

# What one sub-step gives the Newton: the film h = h_base_m + sum_j x_j dh_dx[j] per
# unit of each unknown x_j (and the same films by land for the land solves,
# land_kernel.films_by_land), the BDF history (r_hist_m; bdf_coefficient: BDF2's leading
# coefficient, 1 for backward Euler), the inertia terms, the external load and the oil:
# mu_pa_s at the film temperature, its rheology over the film (rheology.FilmRheology) and
# the pressure its viscosity sees (the last accepted sub-step's: lagged_pressure_pa).
Case = namedtuple('Case', [
    'h_base_m', 'dh_dx', 'films_by_land', 'r_hist_m', 'mass_term', 'inertia', 'ext_force_n',
    'ext_moment_nm', 'mu_pa_s', 'u_liner_m_s', 'contact_shear', 'tan_conrod', 'storage_per_s',
    'bdf_coefficient', 'dt_s', 'modes', 'compliance_m_per_n', 'modal_weights', 'load_weights',
    'rheology', 'lagged_pressure_pa'])

# What stays fixed for a Simulation: load weights, land layout, contact model, the flow
# factors of the Reynolds equation (flow_factors.kernel_flow_factors).
Skirt = namedtuple('Skirt', [
    'w_force', 'w_moment', 'wf_force', 'wf_moment', 'node_area_m2', 'land_free',
    'dirichlet_c', 'axial_spacing_m', 'circumferential_spacing_m', 'skirt_length_m',
    'contact_kind', 'contact_params', 'contact_ln_x', 'contact_ln_delta', 'flow_factors'])

# min_film_m: the thinnest film a settled sub-step may have (Simulation's film guard);
# trust_ratio: the largest relative film change of one Newton step (0.5; recovery uses less).
Settings = namedtuple('Settings', [
    'eccentricity_tolerance_m', 'max_iterations', 'switch_tolerance', 'superposition_steps',
    'min_film_m', 'trust_ratio'])

# One solved trial. z, scales, solved: the lands' superposition data (land_kernel; z is
# (n_lands, n_s, n_c, 1 + n_x): per node its solution, then its solution per unit of each film).
State = namedtuple('State', [
    'ok', 'x', 'h', 'p', 'theta', 'p_c', 'friction', 'force', 'moment', 'modal', 'residual',
    'jacobian', 'z', 'scales', 'solved'])

# Entries of the counters array the stepper keeps (Simulation.solver_counts).
FACTORIZATIONS = 0     # band LU factorisations (both lands)
LAND_SOLVES = 1        # exact solves of both lands
SUBSTEPS = 2           # sub-steps
BACKTRACKS = 3         # Newton steps halved (one more land solve each)
FAILED_STARTS = 4      # starts the lands could not take (one more land solve each)
SUPERPOSED = 5         # sub-steps settled by a superposition step

# Status of solve_substep.
SOLVED = 0
HELD = 1


@njit(cache=True, nogil=True, error_model='numpy')
def friction(p, theta, h, p_c, mu_pa_s, u_liner, contact_shear, tan_conrod, skirt):
    """(F_f, F_f tan(phi), M_f, film part, contact part) of the shear on the skirt [N, N m]."""
    f_h, f_c, m_f = shear_sums(p, theta, h, p_c, mu_pa_s, u_liner, contact_shear,
                               skirt.wf_force, skirt.wf_moment, skirt.axial_spacing_m)
    f_f = f_h + f_c
    return np.array([f_f, f_f * tan_conrod, m_f, f_h, f_c])


@njit(cache=True, nogil=True, error_model='numpy')
def _loads(p, p_c, case, skirt):
    """Lateral force, moment and modal forces of the normal pressure p + p_c."""
    force, moment = pressure_loads(p, p_c, skirt.w_force, skirt.w_moment)
    n_modes = case.modes.shape[0]
    modal = np.zeros(n_modes)
    if n_modes:
        modal = case.modal_weights @ (p + p_c).ravel()
    return force, moment, modal


@njit(cache=True, nogil=True, error_model='numpy')
def modal_weights(modes, node_area_m2):
    """Mode shapes times node areas (n_modes, nodes): V^T F = weights @ pressure."""
    n_modes = modes.shape[0]
    return (modes * node_area_m2).reshape(n_modes, -1)


@njit(cache=True, nogil=True, error_model='numpy')
def load_weights(w_force, w_moment, weights):
    """Per node (nodes, 2 + n_modes): its force and moment weights, then its modal weights."""
    n_nodes = w_force.size     # weights is (0, 0) for a rigid skirt
    out = np.empty((n_nodes, 2 + weights.shape[0]))
    force, moment = w_force.reshape(n_nodes), w_moment.reshape(n_nodes)
    for node in range(n_nodes):
        out[node, 0] = force[node]
        out[node, 1] = moment[node]
        for m in range(weights.shape[0]):
            out[node, 2 + m] = weights[m, node]
    return out


@njit(cache=True, nogil=True, error_model='numpy')
def _residual(x, force, moment, modal, fric, case):
    """Imbalance at x: eq. 1 (inertia minus lateral loads), then a / C - V^T F per mode."""
    res = case.mass_term @ x - case.inertia
    res[0] -= case.ext_force_n + fric[1] + force
    res[1] -= case.ext_moment_nm + fric[2] + moment
    for k in range(modal.shape[0]):
        res[2 + k] = x[2 + k] / case.compliance_m_per_n[k] - modal[k]
    return res


@njit(cache=True, nogil=True, error_model='numpy')
def viscosity_pa_s(h, case):
    """Return the oil's viscosity at each node of film h (rheology.film_viscosity) [Pa s]."""
    mu = np.empty(h.shape)
    film_viscosity(case.mu_pa_s, case.u_liner_m_s, h, case.lagged_pressure_pa, case.rheology,
                   mu)
    return mu


@njit(cache=True, nogil=True, error_model='numpy')
def viscosity_and_slope(h, case):
    """Return the viscosity at each node of film h [Pa s] and its slope d mu / d h [Pa s / m]."""
    mu = np.empty(h.shape)
    slope = np.empty(h.shape)
    film_viscosity_slope(case.mu_pa_s, case.u_liner_m_s, h, case.lagged_pressure_pa,
                         case.rheology, mu, slope)
    return mu, slope


@njit(cache=True, nogil=True, error_model='numpy')
def _contact(h, skirt):
    return contact_pressure(h, skirt.contact_kind, skirt.contact_params, skirt.contact_ln_x,
                            skirt.contact_ln_delta)


@njit(cache=True, nogil=True, error_model='numpy')
def _load_jacobian(z, scales, dpc_dh, films_by_land, solved, case, skirt):
    """
    d(force, moment, modal forces)/d x_j of the pressure loads: film part dp_j, contact g_j.

    Sums only over the nodes where a derivative can be non-zero: the active nodes
    (dp_j, the scaled z of the lands' superposition data, as pressure_derivatives
    makes it) and those in contact (dpc_dh); cavitated and imposed nodes add exact
    zeros. One matrix product of the loads' weights and the films' derivatives; both
    are gathered node by node from arrays that hold a node's entries together
    (case.load_weights, films_by_land, z).
    """
    n_lands, n_s, n_c, n_films = films_by_land.shape
    n_all = n_lands * n_c
    n_rows = case.load_weights.shape[1]
    live = np.empty(n_s * n_all, dtype=np.int64)
    n_live = 0
    for i in range(n_s):
        for jj in range(n_all):
            k, j = jj // n_c, jj % n_c
            if (skirt.land_free[k, i, j] and not solved[k, i, j]) or dpc_dh[i, jj] != 0.0:
                live[n_live] = i * n_all + jj
                n_live += 1
    if n_live == 0:
        return np.zeros((n_rows, n_films))
    weights = np.empty((n_live, n_rows))
    films = np.empty((n_live, n_films))
    for q in range(n_live):
        node = live[q]
        for r in range(n_rows):
            weights[q, r] = case.load_weights[node, r]
        i, jj = node // n_all, node % n_all
        k, j = jj // n_c, jj % n_c
        active = skirt.land_free[k, i, j] and not solved[k, i, j]
        dpc = dpc_dh[i, jj]
        for f in range(n_films):
            dp = z[k, i, j, f + 1] * scales[k] if active else 0.0
            films[q, f] = dp + dpc * films_by_land[k, i, j, f]
    return weights.T @ films


@njit(cache=True, nogil=True, error_model='numpy')
def _exact(x, guess, use_guess, fric_lagged, case, skirt, sets, counters, work):
    """Solve the lands at x (set guess from a nearby state): fields, residual, Jacobian."""
    dh_dx = case.dh_dx
    h = film_m(case.h_base_m, x, dh_dx)
    mu, dmu = viscosity_and_slope(h, case)
    dx = x - guess.x if use_guess else np.zeros(x.shape[0])
    status, p, theta, z, scales, solved, n_factor = _solve_lands(
        h, case.films_by_land, case.r_hist_m, mu, dmu, case.u_liner_m_s, case.storage_per_s,
        case.bdf_coefficient,
        skirt.axial_spacing_m, skirt.circumferential_spacing_m, skirt.dirichlet_c, sets,
        use_guess, guess.z, guess.scales, guess.solved, dx, work, skirt.flow_factors)
    counters[FACTORIZATIONS] += n_factor
    counters[LAND_SOLVES] += 1
    p_c, dpc_dh = _contact(h, skirt)
    fric = friction(p, theta, h, p_c, mu, case.u_liner_m_s, case.contact_shear,
                    case.tan_conrod, skirt)
    force, moment, modal = _loads(p, p_c, case, skirt)
    res_lagged = _residual(x, force, moment, modal, fric_lagged, case)
    jac = case.mass_term.copy()
    n_modes = case.modes.shape[0]
    if n_modes == 0:
        dp = pressure_derivatives(z, scales, solved, skirt.land_free)
        jac[:2] -= load_derivatives(dp, dpc_dh, dh_dx, skirt.w_force, skirt.w_moment)
    else:   # the elastic skirt: every row in one product over the nodes that carry load
        loads = _load_jacobian(z, scales, dpc_dh, case.films_by_land, solved, case, skirt)
        jac[:2] -= loads[:2]
        jac[2:] = -loads[2:]
        for k in range(n_modes):
            jac[2 + k, 2 + k] += 1.0 / case.compliance_m_per_n[k]
    # The trial's own friction enters the next iteration's residual: it must be finite too.
    ok = status == OK and all_finite(res_lagged) and all_finite(fric)
    return State(ok, x, h, p, theta, p_c, fric, force, moment, modal, res_lagged, jac, z,
                 scales, solved)


@njit(cache=True, nogil=True, error_model='numpy')
def _newton_step(jac, rhs):
    """
    Solve for the Newton step: partial-pivot elimination, least squares if singular.

    Least squares where the film gives no stiffness (e.g. a massless piston on a
    fully cavitated land), so a hard step never fails.
    """
    n = rhs.shape[0]
    if not (all_finite(jac) and all_finite(rhs)):
        return np.zeros(n)
    a = jac.copy()
    b = rhs.copy()
    singular = False
    # Element loops, not row slices: no temporary array per row (the same arithmetic).
    for k in range(n):
        piv = k     # the first largest |a[i, k]|, i >= k, as np.argmax finds it
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[piv, k]):
                piv = i
        if a[piv, k] == 0.0:
            singular = True
            break
        if piv != k:
            for j in range(n):
                a[k, j], a[piv, j] = a[piv, j], a[k, j]
            b[k], b[piv] = b[piv], b[k]
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            b[i] -= f * b[k]
    if not singular:
        for i in range(n - 1, -1, -1):
            s = 0.0
            for j in range(i + 1, n):
                s += a[i, j] * b[j]
            b[i] = (b[i] - s) / a[i, i]
        if all_finite(b):
            return b
    return np.linalg.lstsq(jac, rhs, rcond=1e-12)[0]


@njit(cache=True, nogil=True, error_model='numpy')
def _limited(delta, state, case, settings):
    """
    Scale a step so no film node changes by more than trust_ratio of its gap (trust region).

    A trial whose film is not positive everywhere gets no step at all: it cannot
    be the start of a Newton step (its sub-step then fails the film guard).
    """
    ratio = film_change_ratio(delta, case.dh_dx, state.h)
    limit = settings.trust_ratio
    return delta if ratio <= limit else delta * (limit / ratio)


@njit(cache=True, nogil=True, error_model='numpy')
def _toward_hold(start, hold, case, settings):
    """
    Pull a start toward the hold point until no node's film closes by more than trust_ratio.

    hold keeps the piston where the last sub-step left it, so its film is the
    last accepted one. The film is affine in the unknowns, so the largest
    fraction t of the way from hold to start is exact. Without this an
    extrapolated start could put a node below zero film, where the trust region
    of the Newton steps no longer acts (the cause of issue 14's runaways).
    """
    keep = 1.0 - settings.trust_ratio
    t = 1.0
    g = case.dh_dx
    n_s, n_c = case.h_base_m.shape
    for i in range(n_s):
        for j in range(n_c):
            # The films at start and at hold, as film_m sums them.
            h_s = h_h = case.h_base_m[i, j]
            for k in range(start.shape[0]):
                h_s += start[k] * g[k, i, j]
                h_h += hold[k] * g[k, i, j]
            target = keep * h_h
            if h_s < target:
                gap = h_h - h_s
                t = min(t, (h_h - target) / gap) if gap > 0.0 else 0.0
    t = max(t, 0.0)
    return hold + t * (start - hold)


@njit(cache=True, nogil=True, error_model='numpy')
def _norm(residual, skirt):
    """Size of a residual in N: force, moment over the skirt length, modal forces."""
    total = 0.0
    for k in range(residual.shape[0]):
        r_k = residual[k] / skirt.skirt_length_m if k == 1 else residual[k]
        total += r_k * r_k
    return np.sqrt(total)


@njit(cache=True, nogil=True, error_model='numpy')
def _settled(delta, case, settings):
    """Tell whether a Newton step moves e (and the deformation) by less than the tolerance."""
    tol = settings.eccentricity_tolerance_m
    if max(abs(delta[0]), abs(delta[1])) * case.dt_s / case.bdf_coefficient > tol:
        return False
    for k in range(2, delta.shape[0]):
        if abs(delta[k]) > tol:
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def _predicted(state, x, case, skirt, settings):
    """Fields at x by superposition from state; ok = False if a node would switch."""
    h = film_m(case.h_base_m, x, case.dh_dx)
    n_lands, n_s, n_c = state.solved.shape
    p = np.zeros(h.shape)
    theta = np.ones(h.shape)
    d_x = x - state.x
    n_x = d_x.shape[0]
    tol = settings.switch_tolerance
    ok = True
    for k in range(n_lands):
        free, cav, z, scale = skirt.land_free[k], state.solved[k], state.z[k], state.scales[k]
        # Pass 1: the land's largest predicted |p| sets the switch tolerance.
        p_abs = 1.0
        for i in range(n_s):
            for j in range(n_c):
                if free[i, j] and not cav[i, j]:
                    z_ij = z[i, j, 0]
                    for m in range(n_x):
                        z_ij += d_x[m] * z[i, j, m + 1]
                    p[i, k * n_c + j] = z_ij * scale
                    p_abs = max(p_abs, abs(z_ij * scale))
                    ok = ok and np.isfinite(z_ij)
        p_tol = tol * p_abs
        # Pass 2: switches below the tolerance are projected onto p >= 0, fill <= 1.
        for i in range(n_s):
            for j in range(n_c):
                jj = k * n_c + j
                if cav[i, j]:
                    z_ij = z[i, j, 0]
                    for m in range(n_x):
                        z_ij += d_x[m] * z[i, j, m + 1]
                    th = z_ij
                    if not h[i, jj] > 0.0:
                        ok = False
                    if th > 1.0 + tol:
                        ok = False
                    theta[i, jj] = min(th, 1.0)
                elif free[i, j]:
                    if p[i, jj] < -p_tol:
                        ok = False
                    p[i, jj] = max(p[i, jj], 0.0)
    ok = ok and all_finite(theta) and all_positive(h)
    p_c, _ = _contact(h, skirt)
    fric = friction(p, theta, h, p_c, viscosity_pa_s(h, case), case.u_liner_m_s,
                    case.contact_shear, case.tan_conrod, skirt)
    force, moment, modal = _loads(p, p_c, case, skirt)
    res = _residual(x, force, moment, modal, fric, case)
    return State(ok, x, h, p, theta, p_c, fric, force, moment, modal, res, state.jacobian,
                 state.z, state.scales, state.solved)


@njit(cache=True, nogil=True, error_model='numpy')
def _converged(x, state, case, skirt, settings, sets, counters, work):
    """Damped Newton with exact land solves until the unknowns settle."""
    it = 0
    for it in range(1, settings.max_iterations + 1):
        # Friction is lagged by one iteration: refresh it and the residual it enters.
        fric = state.friction
        residual = _residual(x, state.force, state.moment, state.modal, fric, case)
        delta = _limited(_newton_step(state.jacobian, -residual), state, case, settings)
        if _settled(delta, case, settings):
            return x, state, it, True
        if settings.superposition_steps:
            predicted = _predicted(state, x + delta, case, skirt, settings)
            if predicted.ok and _settled(_newton_step(state.jacobian, -predicted.residual),
                                         case, settings):
                counters[SUPERPOSED] += 1
                return x + delta, predicted, it, True
        t, norm0 = 1.0, _norm(residual, skirt)
        while True:   # backtracking: the sets make the balance only piecewise smooth
            trial = _exact(x + t * delta, state, True, fric, case, skirt, sets, counters,
                           work)
            if trial.ok and _norm(trial.residual, skirt) <= (1.0 - 1e-4 * t) * norm0:
                break
            if t < 1e-3:    # no descent: take the short step if the lands took it
                if not trial.ok:
                    return x, state, it, False
                break
            t *= 0.5
            counters[BACKTRACKS] += 1
        x, state = x + t * delta, trial
    return x, state, it, False


@njit(cache=True, nogil=True, error_model='numpy')
def _field_guess(x, p_guess, theta_guess, sets, template):
    """Return a state whose superposition data reproduce given fields (a set guess)."""
    n_lands, n_s, n_c = sets.shape
    z = np.zeros(template.z.shape)
    for k in range(n_lands):
        for i in range(n_s):
            for j in range(n_c):
                jj = k * n_c + j
                z[k, i, j, 0] = theta_guess[i, jj] if sets[k, i, j] else p_guess[i, jj]
    return State(True, x, template.h, template.p, template.theta, template.p_c,
                 template.friction, 0.0, 0.0, template.modal, template.residual,
                 template.jacobian, z, np.ones(n_lands), sets.copy())


@njit(cache=True, nogil=True, error_model='numpy')
def blank_state(shape, n_x, n_modes, n_lands):
    """Return a State of no solve (no pressure, full film): a sub-step's start and template."""
    n_s, n_all = shape
    n_c = n_all // n_lands
    return State(False, np.zeros(n_x), np.ones(shape), np.zeros(shape), np.ones(shape),
                 np.zeros(shape), np.zeros(5), 0.0, 0.0, np.zeros(n_modes), np.zeros(n_x),
                 np.zeros((n_x, n_x)), np.zeros((n_lands, n_s, n_c, n_x + 1)),
                 np.ones(n_lands), np.zeros((n_lands, n_s, n_c), dtype=np.bool_))


@njit(cache=True, nogil=True, error_model='numpy')
def solve_substep(starts, i_last, case, skirt, settings, sets, counters, p_guess, theta_guess,
                  use_field_guess, work, none):
    """
    Settle one sub-step from the first start the lands can take.

    starts (n, n_x): trial unknowns in order of preference; starts[i_last] is
    the hold point (the piston stays where the last sub-step left it), toward
    which every other start is pulled until no film node closes by more than
    settings.trust_ratio (_toward_hold). sets: cavitated sets, updated in place.
    work: the land solves' scratch (land_kernel.land_work); none: a blank_state,
    only read (made once per step, not per sub-step).
    p_guess, theta_guess: fields expected at this sub-step (extrapolated from
    the last ones) that predict the cavitated set of the first solve.
    Returns (status, x, state, iterations, converged); HELD when no start
    could be solved: the piston is held at starts[i_last] with no film pressure.
    A settled sub-step whose film is thinner than settings.min_film_m anywhere,
    or whose friction is not finite, is not converged.
    """
    shape = case.h_base_m.shape
    state = none
    hold = starts[i_last]
    for i in range(starts.shape[0]):
        x = _toward_hold(starts[i], hold, case, settings)
        guess = _field_guess(x, p_guess, theta_guess, sets, none) if use_field_guess else none
        state = _exact(x, guess, use_field_guess, np.zeros(5), case, skirt, sets, counters,
                       work)
        if state.ok:
            break
        counters[FAILED_STARTS] += 1
    if not state.ok:
        x = starts[i_last].copy()
        h = film_m(case.h_base_m, x, case.dh_dx)
        p_c, _ = _contact(h, skirt)
        held = State(False, x, h, np.zeros(shape), np.ones(shape), p_c, np.zeros(5), 0.0, 0.0,
                     none.modal, none.residual, none.jacobian, none.z, none.scales, none.solved)
        return HELD, x, held, 0, False
    x, state, it, converged = _converged(state.x, state, case, skirt, settings, sets,
                                         counters, work)
    physical = np.min(state.h) >= settings.min_film_m and all_finite(state.friction)
    return SOLVED, x, state, it, converged and physical
