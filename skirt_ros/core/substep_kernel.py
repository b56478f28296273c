"""
The sub-steps of one crank step, compiled: BDF2 history, films per unit rate, Newton, error.

Each sub-step integrates the eccentricities and the oil content by
variable-step BDF2 (backward Euler on the very first one), so the film is
affine in the unknowns, h = h_base + sum_j x_j dh_dx_j, and newton_kernel
settles them. `Simulation._advance` hands over the step's crank angles and
pressures, the stepper's one state (core/stepper_state.py: three flat buffers)
and the fixed model as plain tuples (kernel_model); this kernel computes the
sub-steps' kinematics, oil and loads, updates the state in place and writes
only the last sub-step's fields and scalars, since boxing arrays and tuples for
Python cost more than the Newton.
"""

from collections import namedtuple
import math

from numba import njit
import numpy as np

from skirt_ros.core.dynamics import external_load, gas_force_of_n
from skirt_ros.core.kinematics import crank_state
from skirt_ros.core.land_kernel import films_by_land, land_work
from skirt_ros.core.newton_kernel import blank_state, Case, load_weights, modal_weights
from skirt_ros.core.newton_kernel import Settings, Skirt
from skirt_ros.core.newton_kernel import solve_substep, SUBSTEPS, viscosity_pa_s
from skirt_ros.core.rheology import CST_TO_M2_S, FilmRheology, liner_temperature_at_c
from skirt_ros.core.rheology import vogel_cst
from skirt_ros.core.step_kernels import all_finite, field_summary, film_m, shear_sums
from skirt_ros.core.stepper_state import copy_buffers, forget_history, state_views_kernel

# Loads and oil of each sub-step (arrays, one entry per sub-step).
Loads = namedtuple('Loads', [
    'mu_pa_s', 'u_liner_m_s', 'contact_shear', 'tan_conrod', 'ext_force_n', 'ext_moment_nm',
    'oil_temperature_c'])

# Rows of advance's fields_out: the last sub-step's fields.
FILM, PRESSURE, FILL, CONTACT_PRESSURE = 0, 1, 2, 3

# Entries of advance's figures_out: the scalars of the last sub-step that the guards and
# the StepResult need. ITERATIONS ... E_FINITE: Newton iterations of all sub-steps,
# converged (1.0 or 0.0), e finite; FRICTION: 5 entries (F_f, F_f tan, M_f, film part,
# contact part); SUMMARY: 7 (contact load, normal load, cavitated area, min film, max p,
# max p_c, Couette friction), over the nodes given; KINEMATICS: 7, the
# kinematics.KinematicState at the last sub-step's crank angle; then its oil; OPENINGS: 2,
# the largest deformation of the top and of the bottom row (the guards' gap limits).
ITERATIONS, CONVERGED, E_FINITE = 0, 1, 2
FRICTION, SUMMARY, KINEMATICS = 3, 8, 15
VISCOSITY, OIL_TEMPERATURE, OPENINGS = 22, 23, 24
N_FIGURES = 26

# The engine, oil and contact as the sub-steps' loads need them (Simulation._engine_model):
# the slider-crank (kinematics.SliderCrank.kernel_args), the liner temperatures, the oil
# (rheology.VogelOil.kernel_args), the gas force and the masses, C_f; last the oil over the
# film (rheology.FilmRheology: shear thinning, pressure-viscosity).
EngineModel = namedtuple('EngineModel', [
    'crank_radius_m', 'conrod_length_m', 'pin_offset_m', 'x_top_m', 'stroke_m',
    'liner_temperature_tdc_c', 'liner_temperature_bdc_c', 'oil_density_kg_m3', 'vogel_a0_cst',
    'vogel_theta1_c', 'vogel_theta2_c', 'crankcase_pressure_pa', 'piston_area_m2',
    'piston_mass_kg', 'pin_mass_kg', 'cg_offset_m', 'boundary_friction_coefficient',
    'film_rheology'])


def kernel_model(engine, mass, h_rigid_m, dh_de, modes, compliance, skirt,
                 time_error_tolerance_m):
    """
    Return what advance takes as its model: the fixed inputs of a Simulation, plain tuples.

    engine: an EngineModel; skirt: a newton_kernel.Skirt. Plain tuples, since numba
    types a namedtuple argument in Python on every call (about 0.3 us per field) and
    a plain tuple in C; advance rebuilds the namedtuples. The modes' load weights are
    made here, once per model, in both layouts the Newton reads.
    """
    weights = modal_weights(modes, skirt.node_area_m2)
    node_weights = load_weights(skirt.w_force, skirt.w_moment, weights)
    return (tuple(engine[:-1]), tuple(engine.film_rheology), mass, h_rigid_m, dh_de, modes,
            compliance, weights, node_weights, tuple(skirt), float(time_error_tolerance_m))


@njit(cache=True, nogil=True)
def contact_shear_per_pa(u_piston_m_s, boundary_friction_coefficient):
    """Boundary shear per contact pressure: -C_f sign(u_piston), opposing the sliding."""
    if u_piston_m_s == 0.0:
        return 0.0
    return -boundary_friction_coefficient * math.copysign(1.0, u_piston_m_s)


@njit(cache=True, nogil=True)
def substep_loads(phi_rad, p_cyl_pa, omega_rad_s, engine):
    """
    Return the Loads of sub-steps at crank angles phi_rad [rad], cylinder pressures p_cyl_pa.

    Per sub-step: the slider-crank, the oil at the liner temperature beside the
    skirt middle (rheology.oil_temperature_c), the gas and inertia loads
    (dynamics.external_force_moment), the boundary shear; the liner slides at
    -dx/dt past the skirt.
    """
    n_sub = phi_rad.shape[0]
    loads = Loads(np.empty(n_sub), np.empty(n_sub), np.empty(n_sub), np.empty(n_sub),
                  np.empty(n_sub), np.empty(n_sub), np.empty(n_sub))
    for k in range(n_sub):
        x_m, u_piston, accel, conrod, _, _ = crank_state(
            phi_rad[k], omega_rad_s, engine.crank_radius_m, engine.conrod_length_m,
            engine.pin_offset_m, engine.x_top_m)
        temp_c = liner_temperature_at_c(x_m, engine.stroke_m, engine.liner_temperature_tdc_c,
                                        engine.liner_temperature_bdc_c)
        if temp_c + engine.vogel_theta2_c <= 0.0:
            raise ValueError('oil temperature must be > -theta2 for the Vogel equation')
        loads.oil_temperature_c[k] = temp_c
        loads.mu_pa_s[k] = engine.oil_density_kg_m3 * CST_TO_M2_S * vogel_cst(
            temp_c, engine.vogel_a0_cst, engine.vogel_theta1_c, engine.vogel_theta2_c)
        tan_conrod = math.tan(conrod)
        gas_n = gas_force_of_n(p_cyl_pa[k], engine.crankcase_pressure_pa,
                               engine.piston_area_m2)
        force, moment = external_load(gas_n, accel, tan_conrod, engine.piston_mass_kg,
                                      engine.pin_mass_kg, engine.pin_offset_m,
                                      engine.cg_offset_m)
        loads.u_liner_m_s[k] = -u_piston
        loads.contact_shear[k] = contact_shear_per_pa(u_piston,
                                                      engine.boundary_friction_coefficient)
        loads.tan_conrod[k] = tan_conrod
        loads.ext_force_n[k] = force
        loads.ext_moment_nm[k] = moment
    return loads


@njit(cache=True, nogil=True)
def _difference(a, x, b, y):
    """Return a x - b y of two grids in one loop: numpy's arithmetic without its temporaries."""
    out = np.empty(x.shape)
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            out[i, j] = a * x[i, j] - b * y[i, j]
    return out


@njit(cache=True, nogil=True)
def _extrapolated(last, before, ratio):
    """Return last + ratio (last - before) of two grids in one loop, as numpy computes it."""
    out = np.empty(last.shape)
    for i in range(last.shape[0]):
        for j in range(last.shape[1]):
            out[i, j] = last[i, j] + ratio * (last[i, j] - before[i, j])
    return out


@njit(cache=True, nogil=True)
def _accurate(state, dt_s, e_m, tolerance_m):
    """
    Record e after a sub-step of dt_s; tell whether Milne's BDF2 error estimate is in tolerance.

    The predictor through the three previous points (3 e_n - 3 e_n-1 + e_n-2)
    and the corrector differ by (11/2) times the BDF2 local error; points of
    another step length are dropped. tolerance_m = 0: no check.
    """
    n = state.n_points[0]
    last_dt = state.points_dt_s[0]
    if n and abs(last_dt - dt_s) > 1e-9 * max(abs(last_dt), abs(dt_s)):
        n = 0
    if n == 4:
        for i in range(3):
            state.e_points_m[i] = state.e_points_m[i + 1]
        n = 3
    state.e_points_m[n] = e_m
    state.points_dt_s[0] = dt_s
    n += 1
    state.n_points[0] = n
    if n < 4 or tolerance_m == 0.0:
        return True
    points = state.e_points_m
    error = (2.0 / 11.0) * np.max(np.abs(points[3] - (3.0 * points[2] - 3.0 * points[1]
                                                      + points[0])))
    state.step_error_m[0] = error
    return error <= tolerance_m


@njit(cache=True, nogil=True)
def advance(buffers, saved_buffers, redo, restart, prev_deg, d_phi_deg, p_prev_pa, p_cyl_pa,
            n_sub, omega_rad_s, dt_s, model, settings_values, counters, fields_out, figures_out):
    """
    Advance d_phi_deg from prev_deg in n_sub sub-steps of dt_s, in place; see _advance.

    buffers, saved_buffers: the (floats, flags, counts) of the StepperState and of
    its copy from before the step (stepper_state.state_views); model: kernel_model's
    tuple; settings_values: a newton_kernel.Settings as a plain tuple. The cylinder
    pressure goes linearly from p_prev_pa to p_cyl_pa over the sub-steps.
    figures_out (N_FIGURES,) receives the scalars, fields_out (4, *grid) the fields.
    """
    (engine_values, rheology_values, mass, h_rigid_m, dh_de, modes, compliance, weights,
     node_weights, skirt_values, time_error_tolerance_m) = model
    engine = EngineModel(*engine_values, FilmRheology(*rheology_values))
    skirt = Skirt(*skirt_values)
    settings = Settings(*settings_values)
    n_s, n_all = h_rigid_m.shape
    n_lands = skirt.land_free.shape[0]
    state = state_views_kernel(buffers[0], buffers[1], buffers[2], n_s, n_all, n_lands,
                               modes.shape[0])
    saved = state_views_kernel(saved_buffers[0], saved_buffers[1], saved_buffers[2], n_s,
                               n_all, n_lands, modes.shape[0])
    # Crank angle and cylinder pressure at the end of each sub-step (Simulation's arithmetic).
    phi_rad = np.empty(n_sub)
    p_sub = np.empty(n_sub)
    for k in range(n_sub):
        fraction = (k + 1) / n_sub
        phi_rad[k] = math.radians((prev_deg + d_phi_deg * fraction) % 720.0)
        p_sub[k] = p_prev_pa + (p_cyl_pa - p_prev_pa) * fraction
    iterations, converged, e_finite = _substeps(
        state, saved, redo, restart, phi_rad, p_sub, omega_rad_s, engine, dt_s, mass,
        h_rigid_m, dh_de, modes, compliance, weights, node_weights, skirt, settings,
        time_error_tolerance_m, counters, fields_out, figures_out)
    figures_out[ITERATIONS] = iterations
    figures_out[CONVERGED] = 1.0 if converged else 0.0
    figures_out[E_FINITE] = 1.0 if e_finite else 0.0
    last = n_sub - 1
    kin = crank_state(phi_rad[last], omega_rad_s, engine.crank_radius_m,
                      engine.conrod_length_m, engine.pin_offset_m, engine.x_top_m)
    figures_out[KINEMATICS] = phi_rad[last]
    for i in range(6):
        figures_out[KINEMATICS + 1 + i] = kin[i]


@njit(cache=True, nogil=True)
def _substeps(state, saved, redo, restart, phi_rad, p_cyl_pa, omega_rad_s, engine, dt_s, mass,
              h_rigid_m, dh_de, modes, compliance, weights, node_weights, skirt, settings,
              time_error_tolerance_m, counters, fields_out, figures_out):
    """
    Run len(phi_rad) sub-steps of dt_s from the StepperState state, in place.

    phi_rad, p_cyl_pa: crank angle and cylinder pressure at the end of each
    sub-step; omega_rad_s, engine: crank speed, EngineModel (substep_loads).

    saved: the state before the step. redo: start again from saved (a retry);
    else saved takes a copy of state first. restart: drop the BDF2 history.
    h_rigid_m: clearance plus barrel profile; dh_de (2, ...): film per unit e_t,
    e_b; modes, compliance: the elastic modes (none for a rigid skirt), weights and
    node_weights their loads' weights (kernel_model).
    fields_out (4, *grid) receives the last sub-step's film, pressure, fill and
    contact pressure, figures_out its friction, summary and oil (FRICTION,
    SUMMARY, VISCOSITY, OIL_TEMPERATURE, OPENINGS). Returns (iterations, converged, e finite);
    a sub-step whose lands could not be solved, or whose Milne error is above
    time_error_tolerance_m, is not converged.
    """
    loads = substep_loads(phi_rad, p_cyl_pa, omega_rad_s, engine)
    if redo:
        copy_buffers(saved.buffers, state.buffers)
    else:
        copy_buffers(state.buffers, saved.buffers)
    if restart:
        forget_history(state)
    n_sub = loads.mu_pa_s.shape[0]
    n_modes = modes.shape[0]
    n_x = 2 + n_modes
    n_lands, n_s, n_c = state.cavitated.shape
    work = land_work(n_s, n_c, n_x)
    blank = blank_state(h_rigid_m.shape, n_x, n_modes, n_lands)
    no_pressure = np.zeros(h_rigid_m.shape)
    # The films per unit of each unknown, the modes' fixed; the rates' set per sub-step.
    dh_dx = np.empty((n_x,) + h_rigid_m.shape)
    dh_dx[2:] = modes
    films = np.empty((n_lands, n_s, n_c, n_x))
    films_by_land(dh_dx, 2, n_x, films)
    iterations, converged, e_finite = 0, True, True
    e, rate, content = state.e_m, state.e_rate_m_s, state.content_m
    for k in range(n_sub):
        has_history = state.dt_before_s[0] > 0.0
        e_hist, rate_hist = np.empty(2), np.empty(2)
        if has_history:     # BDF2 with variable steps
            step_ratio = dt_s / state.dt_before_s[0]
            bdf_coefficient = (1.0 + 2.0 * step_ratio) / (1.0 + step_ratio)
            c1, c2 = 1.0 + step_ratio, step_ratio * step_ratio / (1.0 + step_ratio)
            for i in range(2):  # element loops: numpy's arithmetic without its temporaries
                e_hist[i] = (c1 * e[i] - c2 * state.e_before_m[i]) / bdf_coefficient
                rate_hist[i] = c1 * rate[i] - c2 * state.e_rate_before_m_s[i]
            r_hist = _difference(c1, content, c2, state.content_before_m)
        else:               # backward Euler on the very first step
            bdf_coefficient, r_hist = 1.0, content.copy()
            e_hist[:] = e
            rate_hist[:] = rate
        # Unknowns x: the two eccentricity rates, then the elastic mode amplitudes [m].
        dh_dx[0] = dh_de[0] * (dt_s / bdf_coefficient)
        dh_dx[1] = dh_de[1] * (dt_s / bdf_coefficient)
        films_by_land(dh_dx, 0, 2, films)
        x_last = np.empty(n_x)
        x_last[:2] = rate
        x_last[2:] = state.amplitudes_m
        mass_term = np.zeros((n_x, n_x))
        mass_term[:2, :2] = mass * (bdf_coefficient / dt_s)
        inertia = np.zeros(n_x)
        inertia[:2] = mass @ rate_hist / dt_s
        h_base = np.empty(h_rigid_m.shape)
        for i in range(n_s):
            for j in range(h_rigid_m.shape[1]):
                h_base[i, j] = h_rigid_m[i, j] + dh_de[0, i, j] * e_hist[0] + \
                    dh_de[1, i, j] * e_hist[1]
        # The viscosity sees the pressure of the last accepted sub-step (lagged; none at first).
        lagged_p = state.field_pressure_pa[1] if state.n_fields[0] > 0 else no_pressure
        case = Case(h_base, dh_dx, films, r_hist, mass_term, inertia, loads.ext_force_n[k],
                    loads.ext_moment_nm[k], loads.mu_pa_s[k], loads.u_liner_m_s[k],
                    loads.contact_shear[k], loads.tan_conrod[k], 1.0 / dt_s,
                    bdf_coefficient, dt_s, modes, compliance, weights, node_weights,
                    engine.film_rheology, lagged_p.copy())
        # Start from the rates extrapolated linearly, else the last rates, else rest, else
        # the rates that hold the piston where it is (e stays e). The last is the hold
        # point: solve_substep pulls the other starts toward it so that no film node
        # closes by more than settings.trust_ratio of its last accepted gap.
        n_starts = 4 if has_history else 3
        starts = np.empty((n_starts, n_x))
        for i in range(n_starts):
            starts[i] = x_last
        if has_history:
            for i in range(2):
                starts[0, i] = 2.0 * rate[i] - state.e_rate_before_m_s[i]
            # The mode amplitudes are states, not rates: extrapolated linearly in time.
            # Their last values lag the extrapolated e by a sub-step, a start so far off
            # near firing that it cost 2.6x the land solves (docs/ELASTIC.md).
            ratio = dt_s / state.dt_before_s[0]
            for m in range(n_modes):
                starts[0, 2 + m] = state.amplitudes_m[m] + ratio * (
                    state.amplitudes_m[m] - state.amplitudes_before_m[m])
        starts[n_starts - 2, :2] = 0.0
        for i in range(2):
            starts[n_starts - 1, i] = (e[i] - e_hist[i]) * (bdf_coefficient / dt_s)
        # The fields extrapolated from the last two sub-steps predict the cavitated sets.
        two_fields = state.n_fields[0] == 2
        if two_fields:
            p_before, p_last = state.field_pressure_pa[0], state.field_pressure_pa[1]
            fill_before, fill_last = state.field_fill[0], state.field_fill[1]
            extrapolation_ratio = dt_s / state.field_dt_s[1]
            p_guess = _extrapolated(p_last, p_before, extrapolation_ratio)
            fill_guess = _extrapolated(fill_last, fill_before, extrapolation_ratio)
        else:
            p_guess, fill_guess = h_base, h_base
        _, x, sub, it, ok = solve_substep(starts, n_starts - 1, case, skirt, settings,
                                          state.cavitated, counters, p_guess, fill_guess,
                                          two_fields, work, blank)
        iterations += it
        counters[SUBSTEPS] += 1
        converged = converged and ok
        e_new = np.empty(2)
        for i in range(2):
            e_new[i] = e_hist[i] + x[i] * (dt_s / bdf_coefficient)
        state.e_before_m[:] = e
        state.amplitudes_before_m[:] = state.amplitudes_m
        state.e_rate_before_m_s[:] = rate
        state.content_before_m[:] = content
        state.dt_before_s[0] = dt_s
        e[:] = e_new
        rate[:] = x[:2]
        for i in range(n_s):
            for j in range(h_rigid_m.shape[1]):
                content[i, j] = sub.theta[i, j] * sub.h[i, j]
        state.amplitudes_m[:] = x[2:]
        state.field_pressure_pa[0] = state.field_pressure_pa[1]
        state.field_fill[0] = state.field_fill[1]
        state.field_dt_s[0] = state.field_dt_s[1]
        state.field_pressure_pa[1] = sub.p
        state.field_fill[1] = sub.theta
        state.field_dt_s[1] = dt_s
        state.n_fields[0] = min(state.n_fields[0] + 1, 2)
        e_finite = e_finite and all_finite(e_new)
        converged = _accurate(state, dt_s, e_new, time_error_tolerance_m) and converged
    # The deformation, amplitudes times mode shapes (Simulation.elastic_m), once a step.
    state.elastic_m[:, :] = film_m(np.zeros(h_rigid_m.shape), state.amplitudes_m, modes)
    fields_out[FILM] = sub.h
    fields_out[PRESSURE] = sub.p
    fields_out[FILL] = sub.theta
    fields_out[CONTACT_PRESSURE] = sub.p_c
    last = n_sub - 1
    # The film's Couette friction alone (a guard): the shear sums with no pressure gradient.
    couette, _, _ = shear_sums(np.zeros(sub.h.shape), sub.theta, sub.h, sub.p_c,
                               viscosity_pa_s(sub.h, case), loads.u_liner_m_s[last], 0.0,
                               skirt.wf_force, skirt.wf_moment, skirt.axial_spacing_m)
    summary = field_summary(sub.h, sub.p, sub.p_c, sub.theta, skirt.node_area_m2)
    for i in range(5):
        figures_out[FRICTION + i] = sub.friction[i]
    for i in range(6):
        figures_out[SUMMARY + i] = summary[i]
    figures_out[SUMMARY + 6] = couette
    figures_out[VISCOSITY] = loads.mu_pa_s[last]
    figures_out[OIL_TEMPERATURE] = loads.oil_temperature_c[last]
    figures_out[OPENINGS] = state.elastic_m[0].max()
    figures_out[OPENINGS + 1] = state.elastic_m[n_s - 1].max()
    return iterations, converged, e_finite
