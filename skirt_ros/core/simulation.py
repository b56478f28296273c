"""
The stepper: one crank step of the coupled skirt problem (MODEL.md section 9).

Per step the unknowns are the eccentricity rates lambda = (de_t/dt, de_b/dt)
at the new time, the pressures or fill fractions of both lands, and the
contact pressure. The eccentricities follow from the rates by backward Euler
(first step) or BDF2, so the film is affine in lambda: h = h0 + sum(lambda_j g_j).
For a fixed cavitated set and a fixed Poiseuille conductance the Reynolds
solution is then linear in lambda too (superposition): one factorisation per
land and three right-hand sides give p = p0 + lambda_t p_t + lambda_b p_b, and
the force and moment balance of eq. 1 becomes a 2x2 problem, solved by Newton
because the contact pressure is non-linear in h. The cavitated sets and the
conductance are then updated and the step repeated until nothing changes
(|dh/h| and |de|/c below the tolerances, no node switched).
"""

from collections import namedtuple
import logging
import math
import time

import numpy as np

from skirt_ros.core import dynamics, flow_factors, friction, guards, newton_kernel
from skirt_ros.core import step_kernels
from skirt_ros.core import substep_kernel
from skirt_ros.core.contact import make_contact_model
from skirt_ros.core.elastic.operators import LowRankCompliance, RigidCompliance
from skirt_ros.core.geometry import skirt_profile_m, SkirtGrid
from skirt_ros.core.kinematics import KinematicState, omega_rad_s, SliderCrank
from skirt_ros.core.results import CycleSummary, StepResult
from skirt_ros.core.reynolds import DIRICHLET, NEUMANN, ReynoldsGrid
from skirt_ros.core.rheology import FilmOil, FilmRheology, newtonian_rheology
from skirt_ros.core.rheology import oil_temperature_c
from skirt_ros.core.stepper_state import copy_buffers, forget_history, new_state


# Largest relative film change of one Newton step (trust region), and the smaller one of
# the recovery's last tries (docs/SOLVER.md, "Guards and recovery").
TRUST_RATIO = 0.5
RECOVERY_TRUST_RATIO = 0.2
# The tries of a step that is not accepted: (sub-step factor, trust ratio, restart the
# BDF2 history from the last good state). The last two also double max_iterations.
RECOVERY = ((1, TRUST_RATIO, False), (2, TRUST_RATIO, False), (4, TRUST_RATIO, False),
            (8, TRUST_RATIO, False), (8, RECOVERY_TRUST_RATIO, False),
            (8, RECOVERY_TRUST_RATIO, True))

# A load basis whose error on its own training loads exceeds this share of the radial
# clearance is named in a warning (Simulation.basis_warning): a log line, not a limit.
BASIS_WARNING_CLEARANCE_FRACTION = 0.1

# Work done by a Simulation so far (Simulation.solver_work): band LU factorisations
# (both lands), exact solves of both lands, sub-steps.
SolverWork = namedtuple('SolverWork', ['factorizations', 'land_solves', 'substeps'])

# What one advance (a piece of a step) ends with: the last sub-step's fields, its friction
# (F_f, F_f tan, M_f, film part, contact part), kinematics (a KinematicState of floats) and
# oil, the figures of step_kernels.field_summary plus the Couette friction (the guards'
# and results' scalars), and the largest deformation of the top and bottom rows.
Outcome = namedtuple('Outcome', [
    'film_m', 'pressure_pa', 'fill', 'contact_pressure_pa', 'friction', 'kin', 'mu_pa_s',
    'oil_temperature_c', 'summary', 'openings_m'])


class Simulation:
    """Steps the skirt lubrication model crank step by crank step (one engine, one oil)."""

    def __init__(self, config, compliance=None):
        self.config = config
        eng, pis = config.engine, config.piston
        self.grid = SkirtGrid(config.grid.n_axial, config.grid.n_circumferential,
                              pis.skirt_length_m, pis.skirt_angle_deg, eng.radius_m)
        g = self.grid
        self.crank = SliderCrank.from_engine(eng)
        self.profile_m = skirt_profile_m(config)   # at g.axial_position_m
        self.mass = dynamics.mass_matrix(pis)
        self.w_force, self.w_moment = dynamics.film_load_weights(g, pis)
        self.wf_force, self.wf_moment = dynamics.friction_load_weights(g, eng)
        self.compliance = compliance if compliance is not None else RigidCompliance()
        self.basis_failure = ''     # why from_config stepped without the load basis
        self._land_area_m2 = g.land_area_m2
        # What the StepResult's side force takes besides the step (_result).
        self._external_load_args = (eng.piston_area_m2, eng.crankcase_pressure_pa, (
            pis.mass_kg, pis.pin_mass_kg, eng.pin_offset_m, eng.cg_offset_m))
        # Film of the centred rigid skirt: clearance plus barrel profile.
        self._h_rigid_m = np.ascontiguousarray(
            pis.radial_clearance_m + self.profile_m[:, None] + np.zeros(g.shape))
        y_frac = g.axial_position_m / pis.skirt_length_m
        # d h / d e_t and d h / d e_b at every node.
        self.dh_de = np.stack([-(1.0 - y_frac)[:, None] * g.cos_theta[None, :],
                               -y_frac[:, None] * g.cos_theta[None, :]])
        nc = g.n_circumferential
        # Imposed pressure (p = 0) on the c edge of each land that faces the other land's
        # gap (lo, hi); the thrust plane is a symmetry line (zero gradient).
        self.land_dirichlet_c = np.array([[False, True], [True, False]])
        self.lands = tuple(
            ReynoldsGrid(g.n_axial, nc, g.axial_spacing_m, g.circumferential_spacing_m,
                         c_lo=DIRICHLET if lo else NEUMANN, c_hi=DIRICHLET if hi else NEUMANN)
            for lo, hi in self.land_dirichlet_c)
        self.land_free = np.array([~land.dirichlet for land in self.lands])
        self.set_oil(config.oil.film)
        self.set_boundary_friction_coefficient(config.contact.boundary_friction_coefficient)
        self.contact = make_contact_model(config.contact)
        kind, params, ln_x, ln_delta = self.contact.kernel_args()
        self._skirt = newton_kernel.Skirt(
            w_force=self.w_force, w_moment=self.w_moment, wf_force=self.wf_force,
            wf_moment=self.wf_moment, node_area_m2=g.node_area_m2, land_free=self.land_free,
            dirichlet_c=self.land_dirichlet_c, axial_spacing_m=g.axial_spacing_m,
            circumferential_spacing_m=g.circumferential_spacing_m,
            skirt_length_m=pis.skirt_length_m, contact_kind=kind, contact_params=params,
            contact_ln_x=ln_x, contact_ln_delta=ln_delta,
            flow_factors=flow_factors.kernel_flow_factors(
                config.reynolds.flow_factors, config.contact.roughness_m,
                config.reynolds.surface_pattern_gamma,
                config.reynolds.skirt_roughness_variance_ratio))
        solver = config.solver
        self._settings = newton_kernel.Settings(
            eccentricity_tolerance_m=solver.eccentricity_tolerance * pis.radial_clearance_m,
            max_iterations=solver.max_iterations,
            switch_tolerance=10.0 * solver.pressure_tolerance,
            superposition_steps=solver.superposition_steps,
            min_film_m=guards.min_film_m(config.contact), trust_ratio=TRUST_RATIO)
        # Work done so far, for benchmarks: band factorisations, exact land solves,
        # sub-steps, halved Newton steps, failed starts, sub-steps settled by superposition
        # (indices newton_kernel.FACTORIZATIONS ... SUPERPOSED).
        self.solver_counts = np.zeros(6, dtype=np.int64)
        self._no_modes = (np.zeros((0,) + g.shape), np.zeros(0))   # rigid: no elastic modes
        self._time_error_tolerance_m = solver.time_error_tolerance * pis.radial_clearance_m
        # The rigid skirt's bounds on e (its deformation stays zero).
        self._rigid_e_limits = guards.eccentricity_limits_m(
            pis.radial_clearance_m, self.profile_m, np.zeros(g.shape), self._settings.min_film_m)
        self._state = self._saved = None
        # The kernel's scalar outputs of one advance (its fields get a new array each time:
        # the StepResult keeps them).
        self._figures = np.empty(substep_kernel.N_FIGURES)
        self._model = None      # substep_kernel.kernel_model of the engine and modes in use
        self.reset()

    @classmethod
    def from_config(cls, config):
        """
        Build the Simulation a configuration describes, compliance operator included.

        The one construction path of the node, `skirt sim`, bench, replay and the
        study, so that they all solve the same model (elastic skirt or rigid).
        """
        from skirt_ros.core.elastic import make_compliance
        from skirt_ros.core.elastic.load_basis import load_basis, TrainingFailed
        sim = cls(config)
        el = config.elastic
        sim.compliance = make_compliance(
            sim.grid, enabled=el.enabled, youngs_modulus_pa=el.youngs_modulus_pa,
            poisson_ratio=el.poisson_ratio, wall_thickness_m=el.wall_thickness_m,
            matrix_path=el.matrix_path, rank=el.rank, cache_dir=el.cache_dir,
            pin_to_skirt_top_m=config.piston.pin_to_skirt_top_m)
        if el.enabled and el.load_modes > 0:
            try:
                sim.compliance = load_basis(config, sim.compliance, cls)
            except TrainingFailed as err:
                # The eigenmodes are the model the basis approximates: step with them,
                # and say so (skirt_description, the log) rather than refuse the design.
                sim.basis_failure = str(err)
                logging.getLogger('skirt_ros').warning(
                    '%s; stepping with the eigenmodes instead', err)
        if sim.basis_warning:   # logged like the failure: stderr, or the node's rosout
            logging.getLogger('skirt_ros').warning('%s', sim.basis_warning)
        return sim

    @property
    def basis_warning(self):
        """
        Return a warning if the load basis misses much of its training deformation, else ''.

        Much: more than BASIS_WARNING_CLEARANCE_FRACTION of the radial clearance, where
        the film itself would move by a tenth of its scale (the default design: 5.7 %).
        """
        error = getattr(self.compliance, 'training_error_m', None)
        clearance = self.config.piston.radial_clearance_m
        if error is None or error <= BASIS_WARNING_CLEARANCE_FRACTION * clearance:
            return ''
        return (f'the load basis ({self.config.elastic.load_modes} elastic.load_modes) misses '
                f'up to {1e6 * error:.2f} um of the deformation of its own training loads, '
                f'{100 * error / clearance:.0f} % of the radial clearance: more '
                'elastic.load_modes (or 0, the eigenmodes) bring it down, at a cost per step')

    @property
    def skirt_description(self):
        """
        One line for logs: the skirt model this Simulation steps (load_basis.describe_skirt).

        A load basis adds its largest deformation error on its own training loads.
        """
        from skirt_ros.core.elastic.load_basis import describe_skirt
        text = describe_skirt(self.config, self.basis_failure)
        error = getattr(self.compliance, 'training_error_m', None)
        if error is not None:
            largest = self.compliance.training_deformation_m
            text += (f'; on its training loads |C F - C_W F| <= {1e6 * error:.2f} um, '
                     f'{error / largest:.1e} of the largest |C F| (2-norms over the nodes)')
        return text

    # ----------------------------------------------------------------- run-time settings
    def set_oil(self, oil):
        """
        Use another oil from the next step on: a rheology.FilmOil, or a (Newtonian) VogelOil.

        A VogelOil keeps the configured pressure-viscosity (oil.pressure_viscosity_*).
        """
        if not isinstance(oil, FilmOil):
            alpha = self.config.oil.pressure_viscosity_coefficient_1_pa
            oil = FilmOil(oil, newtonian_rheology(alpha))
        self.oil = oil.vogel
        self.film_rheology = oil.rheology
        self._engine = None     # the next step builds the EngineModel anew

    def set_boundary_friction_coefficient(self, cf):
        """Use another boundary friction coefficient C_f from the next step on."""
        if not (math.isfinite(cf) and 0.0 <= cf <= 1.0):
            raise ValueError(f'contact.boundary_friction_coefficient = {cf!r}: must be in '
                             '[0, 1]')
        self.boundary_friction_coefficient = float(cf)
        self._engine = None

    def reset(self):
        """Forget the state: centred piston at rest, full film."""
        # The stepper's one state (core/stepper_state.py), and its copy from before the
        # step being tried (a rejected try goes back to it).
        self._state = new_state(self.grid.shape, len(self.lands), 0)
        self._saved = new_state(self.grid.shape, len(self.lands), 0)
        self._modal = None       # (operator, modes, compliances) of the elastic coupling
        self.crank_angle_deg = None
        self._pressure_pa = None
        self.cycle = 0
        self._cycle_steps = []
        self._previous_cycle = None
        self._summary = None
        self.last = None
        self._good = None        # fields of the last accepted step (the state to go back to)
        self.failed_steps = 0    # steps whose recovery failed, since the reset
        self._cycle_failed = 0   # of them in the cycle being stepped
        self.cycle_failure_reason = ''   # why the last closed cycle is not valid ('' if it is)

    def resume_after_gap(self):
        """
        Start afresh after a gap in the input: centred piston at rest, full film.

        The live node calls it when its input had a gap (lost samples, a stalled or
        restarted producer). Integrating across the gap as one step ran away, and so
        did restarting from the piston's state before the gap: that state belongs to
        another crank angle (80 gaps in 72,000 deg at 1000 rpm: 1957 of 7894 steps
        not converged, eccentricity 8e98 m; from the centre: none). The cycle in
        progress closes as a partial cycle; the cycle count, the last cycle (for the
        periodic residual) and the elastic modes stay.
        """
        self.close_cycle()
        kept = (self.cycle, self._previous_cycle, self._summary, self._modal)
        self.reset()
        self.cycle, self._previous_cycle, self._summary, self._modal = kept

    # ------------------------------------------------------------ the state, read-only
    @property
    def e(self):
        """Eccentricities (e_t, e_b) [m] after the last step (a copy)."""
        return self._state.e_m.copy()

    @property
    def e_rate(self):
        """Their rates [m/s] (a copy)."""
        return self._state.e_rate_m_s.copy()

    @property
    def content_m(self):
        """Oil content r = fill * h of every node [m] (a copy); None before the first step."""
        return None if self.crank_angle_deg is None else self._state.content_m.copy()

    @property
    def elastic_m(self):
        """Elastic deformation of every node [m] (a copy)."""
        return self._state.elastic_m.copy()

    @property
    def modal_amplitudes_m(self):
        """Elastic mode amplitudes [m] (a copy); None for a rigid skirt."""
        amplitudes = self._state.amplitudes_m
        return amplitudes.copy() if amplitudes.size else None

    @property
    def sets(self):
        """
        Cavitated nodes of each land (n_lands, n_axial, n_circumferential).

        Kept from step to step as the start of the next active-set solve.
        """
        return self._state.cavitated

    @property
    def step_error_m(self):
        """Return the last estimate of the BDF2 error in e [m] (Milne's)."""
        return float(self._state.step_error_m[0])

    def solver_work(self):
        """Work done since the Simulation was built: a SolverWork of counts."""
        counts = self.solver_counts
        return SolverWork(int(counts[newton_kernel.FACTORIZATIONS]),
                          int(counts[newton_kernel.LAND_SOLVES]),
                          int(counts[newton_kernel.SUBSTEPS]))

    # ------------------------------------------------------------------------ stepping
    def step(self, crank_angle_deg, cylinder_pressure_pa, speed_rpm):
        """
        Advance to crank_angle_deg; return the StepResult there.

        Any advance is safe: one larger than solver.step_deg is cut into pieces of
        at most step_deg (the cylinder pressure interpolated linearly between the
        two samples). Each piece is accepted only when it converged and its state
        passes the physical guards (core/guards.py); otherwise it is redone
        (RECOVERY). When every try fails the stepper returns to the last good state
        (held at the new crank angle, BDF2 history restarted), and the result says
        so: converged = False and a short failure_reason. A failed state is never
        the start of the next step.
        """
        phi = float(crank_angle_deg) % 720.0
        if not (math.isfinite(cylinder_pressure_pa) and math.isfinite(speed_rpm)
                and speed_rpm > 0):
            raise ValueError(f'step({crank_angle_deg!r}, {cylinder_pressure_pa!r}, '
                             f'{speed_rpm!r}): need finite pressure and speed > 0 rpm')
        step_deg = self.config.solver.step_deg
        first = self.crank_angle_deg is None
        prev = phi - step_deg if first else self.crank_angle_deg
        d_phi = (phi - prev) % 720.0
        if d_phi == 0.0 and self.last is not None:
            return self.last
        if first:
            self._state.content_m[:] = self._film(self._state.e_m)
        wrapped = (not first) and phi < self.crank_angle_deg
        if wrapped:
            self.close_cycle()
        t0 = time.perf_counter()
        p_prev = cylinder_pressure_pa if self._pressure_pa is None else self._pressure_pa
        n_pieces = max(1, math.ceil(d_phi / step_deg - 1e-9))
        iterations, reason, state = 0, '', None
        piece = d_phi / n_pieces
        for i in range(n_pieces):
            f0, f1 = i / n_pieces, (i + 1) / n_pieces
            state, its, reason = self._advance_checked(
                prev + piece * i, piece, p_prev + (cylinder_pressure_pa - p_prev) * f0,
                p_prev + (cylinder_pressure_pa - p_prev) * f1, speed_rpm)
            iterations += its
            if reason:
                break
            self._good = state
        if reason:
            state = self._hold_last_good(phi, speed_rpm)
            self.failed_steps += 1
            self._cycle_failed += 1
        self.crank_angle_deg = phi
        self._pressure_pa = cylinder_pressure_pa
        result = self._result(state, phi, cylinder_pressure_pa, speed_rpm, iterations,
                              not reason, time.perf_counter() - t0)
        result.failure_reason = reason
        self._cycle_steps.append(result)
        self.last = result
        return result

    def _advance_checked(self, prev_deg, d_phi, p_prev, p_cyl, speed_rpm):
        """
        Advance one piece of at most step_deg, redone until it is accepted (RECOVERY).

        Returns (Outcome, iterations, failure reason); '' when accepted. A rejected
        piece leaves the stepper in the state it started from.
        """
        n_sub = self._substeps(prev_deg, d_phi)
        iterations, reason, outcome = 0, '', None
        for attempt, (factor, trust, restart) in enumerate(RECOVERY):
            settings = self._settings if trust == TRUST_RATIO else self._settings._replace(
                trust_ratio=trust, max_iterations=2 * self._settings.max_iterations)
            settings = tuple(settings)
            try:
                outcome, its, converged, e_finite = self._advance(
                    prev_deg, d_phi, p_prev, p_cyl, speed_rpm, n_sub * factor, settings,
                    attempt > 0, restart)
            except ArithmeticError as err:     # numba raises ZeroDivisionError as Python does
                iterations, reason = iterations + 1, f'solver error ({type(err).__name__})'
                continue
            iterations += its
            reason = self._unphysical(outcome, e_finite)
            if not reason and not converged:
                reason = f'not converged ({n_sub * factor} sub-steps)'
            if not reason:
                return outcome, iterations, ''
        copy_buffers(self._saved.buffers, self._state.buffers)
        return outcome, iterations, reason

    def _unphysical(self, outcome, e_finite):
        """
        Return why an advance's end state is not physical, or ''.

        The sub-steps before the last are checked by the kernel (film >= min_film_m
        at every node, finite friction) and for finite e; their deformation
        is not kept, so their eccentricities are not compared with the gap.
        """
        if self._state.amplitudes_m.size:
            e_limits = guards.gap_limits_m(self.config.piston.radial_clearance_m,
                                           self.profile_m, outcome.openings_m,
                                           self._settings.min_film_m)
        else:
            e_limits = self._rigid_e_limits
        if not e_finite:
            return 'non-finite eccentricity'
        contact_load, normal_load, _, h_min, p_max, pc_max, couette = outcome.summary
        e = self._state.e_m
        figures = guards.Figures(
            moft_m=h_min, max_hydrodynamic_pressure_pa=p_max, max_contact_pressure_pa=pc_max,
            contact_load_n=2.0 * contact_load, normal_load_n=2.0 * normal_load,
            eccentricity_top_m=float(e[0]), eccentricity_bottom_m=float(e[1]),
            piston_speed_m_s=float(outcome.kin.piston_speed_m_s),
            friction_force_n=outcome.friction[0], contact_friction_force_n=outcome.friction[4],
            couette_friction_force_n=couette)
        return guards.failure_reason(
            figures, min_film=self._settings.min_film_m, e_limits=e_limits,
            skirt_length_m=self.config.piston.skirt_length_m, land_area_m2=self._land_area_m2)

    def _hold_last_good(self, phi, speed_rpm):
        """
        Return to the last good state, held at crank angle phi; return its fields.

        The BDF2 history and the set predictions restart (backward Euler next),
        since the held state does not lie on the time line they assume. Before any
        good step the good state is the centred piston at rest with a full film.
        """
        forget_history(self._state)
        if self._good is None:
            kin, mu, temp_c = self._kinematics_and_oil(phi, speed_rpm)
            h = self._film(self._state.e_m)
            p_c = self.contact.pressure_pa(h)
            zero, full = np.zeros(h.shape), np.ones(h.shape)
            summary = step_kernels.field_summary(h, zero, p_c, full, self.grid.node_area_m2)
            self._good = Outcome(h, zero, full, p_c, (0.0,) * 5, kin, mu, temp_c,
                                 summary + (0.0,), (0.0, 0.0))
        return self._good

    def _substeps(self, prev_deg, d_phi):
        """Sub-steps of the step from prev_deg over d_phi: finer where it meets the window."""
        solver = self.config.solver
        if len(solver.firing_window_deg) == 2:
            start, end = solver.firing_window_deg
            lo = prev_deg % 720.0
            hi = lo + d_phi
            # The step (lo, hi] may wrap past 720: test it and its copy one cycle back.
            if any(a < end and b > start for a, b in ((lo, hi), (lo - 720.0, hi - 720.0))):
                return solver.firing_substeps
        return solver.substeps

    def _advance(self, prev_deg, d_phi, p_prev, p_cyl, speed_rpm, n_sub, settings, redo,
                 restart):
        """
        Advance d_phi from prev_deg in n_sub sub-steps with the Newton's settings (a tuple).

        redo: start again from the state before the piece (a retry); restart:
        without the BDF2 history. Returns (Outcome, iterations, converged, e finite).
        """
        omega = omega_rad_s(speed_rpm)
        dt = math.radians(d_phi) / omega / n_sub
        modes = self._modes()
        if self._engine is None or self._model is None or (
                modes is not None and self._model[5] is not modes[0]):
            self._engine = self._engine_model()
            if modes is None:
                modes = self._no_modes
            self._model = substep_kernel.kernel_model(
                self._engine, self.mass, self._h_rigid_m, self.dh_de, modes[0], modes[1],
                self._skirt, self._time_error_tolerance_m)
        fields, figures = np.empty((4,) + self.grid.shape), self._figures
        substep_kernel.advance(
            self._state.buffers, self._saved.buffers, redo, restart, prev_deg, d_phi, p_prev,
            p_cyl, n_sub, omega, dt, self._model, settings, self.solver_counts, fields, figures)
        out = figures.tolist()     # the kernel also set the deformation, state.elastic_m
        k, f, m = substep_kernel.KINEMATICS, substep_kernel.FRICTION, substep_kernel.SUMMARY
        outcome = Outcome(fields[substep_kernel.FILM], fields[substep_kernel.PRESSURE],
                          fields[substep_kernel.FILL], fields[substep_kernel.CONTACT_PRESSURE],
                          tuple(out[f:f + 5]),
                          KinematicState(*out[k:k + 7]), out[substep_kernel.VISCOSITY],
                          out[substep_kernel.OIL_TEMPERATURE], tuple(out[m:m + 7]),
                          tuple(out[substep_kernel.OPENINGS:substep_kernel.OPENINGS + 2]))
        return (outcome, int(out[substep_kernel.ITERATIONS]),
                out[substep_kernel.CONVERGED] == 1.0, out[substep_kernel.E_FINITE] == 1.0)

    def _engine_model(self):
        """Return the substep_kernel.EngineModel of the engine, the oil and C_f in use."""
        cfg = self.config
        values = (*self.crank.kernel_args(), cfg.engine.stroke_m,
                  cfg.thermal.liner_temperature_tdc_c, cfg.thermal.liner_temperature_bdc_c,
                  *self.oil.kernel_args(), cfg.engine.crankcase_pressure_pa,
                  cfg.engine.piston_area_m2, cfg.piston.mass_kg, cfg.piston.pin_mass_kg,
                  cfg.engine.cg_offset_m, self.boundary_friction_coefficient)
        # All floats (the rheology's flag a bool): one signature of the compiled kernel.
        r = self.film_rheology
        rheology = FilmRheology(bool(r.shear_thinning), *(float(v) for v in r[1:]))
        return substep_kernel.EngineModel(*(float(v) for v in values), rheology)

    def _kinematics_and_oil(self, phi_deg, speed_rpm):
        """Return the KinematicState, viscosity [Pa s] and oil temperature [degC] at phi_deg."""
        kin = self.crank.state(math.radians(phi_deg), omega_rad_s(speed_rpm))
        cfg = self.config
        temp_c = oil_temperature_c(float(kin.x_m), cfg.engine.stroke_m,
                                   cfg.thermal.liner_temperature_tdc_c,
                                   cfg.thermal.liner_temperature_bdc_c)
        return kin, float(self.oil.viscosity_pa_s(temp_c)), temp_c

    def pop_cycle_summary(self):
        """Return the CycleSummary of the cycle the last step closed, once; else None."""
        summary, self._summary = self._summary, None
        return summary

    def _film(self, e):
        """Film thickness for eccentricities e (profile, clearance, elastic part)."""
        return (self._h_rigid_m + self._state.elastic_m + self.dh_de[0] * e[0]
                + self.dh_de[1] * e[1])

    def _modes(self):
        """Elastic modes (n_modes, *grid.shape) and their compliances [m/N], or None if rigid."""
        if isinstance(self.compliance, RigidCompliance):
            return None
        if getattr(self, '_modal', None) is None or self._modal[0] is not self.compliance:
            op = self.compliance
            if not isinstance(op, LowRankCompliance):
                op = LowRankCompliance.from_dense(op.matrix,
                                                  rel_error=self.config.elastic.modal_error)
            vectors = op.eigenvectors.T.reshape((op.rank,) + self.grid.shape)
            # C-contiguous, as the rigid case's empty arrays: the kernels then take the
            # elastic skirt with the signature compile_kernels compiled (no 5 min compile).
            self._modal = (self.compliance, np.ascontiguousarray(vectors),
                           np.ascontiguousarray(op.eigenvalues_m_per_n))
        vectors, compliances = self._modal[1], self._modal[2]
        # Amplitudes of the current deformation, in a state sized for them: also after a
        # reset (resume_after_gap keeps the modes) or a change of the compliance.
        if self._state.amplitudes_m.size != compliances.size:
            amplitudes = vectors.reshape(compliances.size, -1) @ self._state.elastic_m.ravel()
            self._state = self._resized(self._state, amplitudes)
            self._saved = self._resized(self._saved, amplitudes)
        return vectors, compliances

    def _resized(self, state, amplitudes_m):
        """Return a copy of a StepperState with other mode amplitudes."""
        out = new_state(self.grid.shape, len(self.lands), amplitudes_m.size)
        for name, value in state._asdict().items():
            if name not in ('amplitudes_m', 'amplitudes_before_m', 'buffers'):
                getattr(out, name)[...] = value
        out.amplitudes_m[:] = amplitudes_m
        out.amplitudes_before_m[:] = amplitudes_m
        return out

    def _contact_shear(self, u_piston):
        """Boundary shear per contact pressure: -C_f sign(u_piston), opposing the sliding."""
        return substep_kernel.contact_shear_per_pa(u_piston, self.boundary_friction_coefficient)

    def _friction(self, p, theta, h, p_c, mu, u_liner, u_piston, conrod):
        """Axial friction on the piston (+x): (F_f, F_f tan(phi), M_f, film, contact part)."""
        mu = np.ascontiguousarray(np.broadcast_to(np.asarray(mu, dtype=float), h.shape))
        return tuple(newton_kernel.friction(p, theta, h, p_c, mu, u_liner,
                                            self._contact_shear(u_piston), math.tan(conrod),
                                            self._skirt))

    # ------------------------------------------------------------------------- results
    def _result(self, s, phi, p_cyl, speed_rpm, iterations, converged, wall_s):
        """Return the StepResult of an Outcome s at crank angle phi."""
        g = self.grid
        f_f, _, _, f_h, f_c = s.friction
        u_p = float(s.kin.piston_speed_m_s)
        h, p, p_c, theta = s.film_m, s.pressure_pa, s.contact_pressure_pa, s.fill
        contact_load, normal_load, cavitated, h_min, p_max, pc_max, _ = s.summary
        # The fields cover one side of the thrust plane: the whole skirt is twice that.
        contact_load, normal_load = 2.0 * contact_load, 2.0 * normal_load
        land_area = self._land_area_m2
        stribeck = friction.stribeck_number(s.mu_pa_s, u_p, normal_load, land_area,
                                            self.config.piston.skirt_length_m)
        # The con-rod's side force, F + F_f tan(Phi) (dynamics.external_force_moment's),
        # with the engine's constants looked up once.
        area_m2, crankcase_pa, loads = self._external_load_args
        tan_phi = math.tan(s.kin.conrod_angle_rad)
        force_n, _ = dynamics.external_load((p_cyl - crankcase_pa) * area_m2,
                                            s.kin.piston_acceleration_m_s2, tan_phi, *loads)
        e = self._state.e_m
        return StepResult(
            cycle=self.cycle, crank_angle_deg=phi, speed_rpm=float(speed_rpm),
            cylinder_pressure_pa=float(p_cyl), piston_speed_m_s=u_p,
            friction_force_n=f_f, hydrodynamic_friction_force_n=f_h,
            contact_friction_force_n=f_c, power_loss_w=-f_f * u_p,
            moft_m=h_min, max_hydrodynamic_pressure_pa=p_max,
            max_contact_pressure_pa=pc_max, contact_load_n=contact_load,
            side_force_n=force_n + f_f * tan_phi, eccentricity_top_m=float(e[0]),
            eccentricity_bottom_m=float(e[1]),
            tilt_rad=float((e[1] - e[0]) / self.config.piston.skirt_length_m),
            oil_temperature_c=s.oil_temperature_c, viscosity_pa_s=s.mu_pa_s,
            stribeck_number=stribeck,
            friction_coefficient=friction.friction_coefficient(f_f, normal_load),
            cavitated_area_fraction=2.0 * cavitated / land_area,
            solver_iterations=int(iterations),
            solver_time_s=wall_s, converged=bool(converged),
            axial_position_m=g.axial_position_m, theta_rad=g.theta_rad,
            film_thickness_m=h, hydrodynamic_pressure_pa=p, fill_fraction=theta,
            contact_pressure_pa=p_c, elastic_deformation_m=self._state.elastic_m.copy())

    def close_cycle(self):
        """
        Summarise the steps since the last close as one cycle (also done at the 720 wrap).

        Does nothing when no step is pending, so closing before the wrap is safe.
        """
        steps = self._cycle_steps
        if not steps:
            return
        # The steps' scalars as columns: one pass over the StepResults.
        angle_deg, f, power, moft, e_top, e_bottom, speed, p_max, pc_max = np.array(
            [(s.crank_angle_deg, s.friction_force_n, s.power_loss_w, s.moft_m,
              s.eccentricity_top_m, s.eccentricity_bottom_m, s.speed_rpm,
              s.max_hydrodynamic_pressure_pa, s.max_contact_pressure_pa) for s in steps]).T
        x = self.crank.x_m(np.radians(angle_deg))
        # Closed trapezoid integral of F_f dx around the cycle (the last step joins the first).
        engine = self.config.engine
        work = friction.friction_work_j(f, x)
        fmep = friction.fmep_pa(f, x, engine.bore_m, engine.stroke_m)
        # Periodic residual: the eccentricities against the previous cycle at the same
        # crank angles (a cycle that started mid-way compares where both have steps).
        ecc = (angle_deg, np.stack([e_top, e_bottom], axis=1))
        residual = float('nan')
        # A cycle that went bad (a failed step, or no positive friction work) is not
        # periodic and is no reference for the next one.
        mean_power = float(np.mean(power))
        reason = ''
        if self._cycle_failed:
            failed = [s.failure_reason for s in steps if s.failure_reason]
            reason = f'{self._cycle_failed} failed steps (first: {failed[0]})'
        elif not (fmep > 0.0 and mean_power > 0.0):
            reason = f'friction work not positive (FMEP {fmep:.4g} Pa)'
        self.cycle_failure_reason = reason
        self._cycle_failed = 0
        if reason:
            self._previous_cycle = None
        if self._previous_cycle is not None:
            before_deg, e_before = self._previous_cycle
            _, now, then = np.intersect1d(angle_deg, before_deg, return_indices=True)
            if now.size:
                residual = float(np.abs(ecc[1][now] - e_before[then]).max()
                                 / self.config.piston.radial_clearance_m)
        self._previous_cycle = None if reason else ecc
        self._summary = CycleSummary(
            cycle=self.cycle, speed_rpm=float(np.mean(speed)),
            fmep_pa=fmep, friction_work_j=work, mean_power_loss_w=mean_power,
            min_moft_m=float(moft.min()),
            min_moft_crank_angle_deg=float(angle_deg[np.argmin(moft)]),
            max_hydrodynamic_pressure_pa=float(p_max.max()),
            max_contact_pressure_pa=float(pc_max.max()),
            periodic_residual=residual,
            periodic=bool(not reason and residual <= self.config.solver.periodic_tolerance),
            n_steps=len(steps), complete=len(steps) == self.config.solver.steps_per_cycle)
        self._cycle_steps = []
        self.cycle += 1
