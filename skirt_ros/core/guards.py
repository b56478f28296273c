"""
Physical guards of an accepted crank step (issue 14): a state outside them never carries on.

Simulation.step accepts a step only when its state is physical; otherwise the
step is redone (more sub-steps, a smaller trust region) and, if it still fails,
the stepper returns to the last good state and reports the failure's reason.
The bounds, and why they are where they are:

- Film: h >= MIN_FILM_FRACTION * Omega at every node. h = 0 means the mean
  planes of the wavy surfaces meet, so the waviness is flattened over its whole
  height; the contact correlations (MODEL 6) are fits for 0 <= delta = Omega - h
  <= Omega and say nothing beyond. The land solve floors the film at
  reynolds.H_FLOOR_M (1 nm), and a "solution" below zero film is an artefact of
  that floor (squeeze pressures of 1e2-1e12 MPa on a 1 nm gap). The 2 % (70 nm
  for the default Omega) keeps every accepted film far above that floor.
- Eccentricities and tilt: each end of the skirt may move at most as far as its
  gap allows, |e| <= c + q(y) + max h_e(y) - h_min; the tilt follows from the two.
- Pressures and loads: finite and below MAX_PRESSURE_PA (an order of magnitude
  above the hardness of a piston aluminium alloy, ~1 GPa), the loads below
  MAX_PRESSURE_PA times the land area; p >= 0 by the active set.
- Friction: the parts that dissipate by themselves oppose the sliding: the
  boundary part -C_f sgn(U) P_c and the film's Couette part mu U theta / h
  (it turns with the sliding only where h < 0). The Poiseuille shear
  -(h/2) dp/dy may push either way near the dead centres, so the power of a
  single step is not bounded below; a cycle's friction work (FMEP) and mean
  power loss must be positive (Simulation.close_cycle).
"""

from collections import namedtuple
import math

from skirt_ros.core.contact import contact_onset_m

# Thinnest film of an accepted step, as a fraction of the wave height Omega.
MIN_FILM_FRACTION = 0.02
# Largest hydrodynamic or contact pressure of an accepted step [Pa].
MAX_PRESSURE_PA = 1e10


def min_film_m(contact_cfg):
    """Thinnest film an accepted step may have [m]: MIN_FILM_FRACTION of the contact onset."""
    return MIN_FILM_FRACTION * contact_onset_m(contact_cfg)


def eccentricity_limits_m(clearance_m, profile_m, elastic_m, min_film):
    """
    Largest |e_t| and |e_b| the gap allows [m]: clearance + profile + deformation - floor.

    profile_m (n_axial,): barrel profile; elastic_m (n_axial, n_c): the
    deformation of the skirt (positive away from the liner).
    """
    openings = [float(elastic_m[row].max()) if elastic_m.size else 0.0 for row in (0, -1)]
    return gap_limits_m(clearance_m, profile_m, openings, min_film)


def gap_limits_m(clearance_m, profile_m, openings_m, min_film):
    """eccentricity_limits_m from the largest deformation of the top and the bottom row."""
    return tuple(clearance_m + float(profile_m[row]) + max(opening, 0.0) - min_film
                 for row, opening in zip((0, -1), openings_m))


# The scalars of a trial step the guards judge (one pass over the fields gives them:
# step_kernels.field_summary and the friction sums). Loads over the whole skirt [N].
Figures = namedtuple('Figures', [
    'moft_m', 'max_hydrodynamic_pressure_pa', 'max_contact_pressure_pa', 'contact_load_n',
    'normal_load_n', 'eccentricity_top_m', 'eccentricity_bottom_m', 'piston_speed_m_s',
    'friction_force_n', 'contact_friction_force_n', 'couette_friction_force_n'])


def failure_reason(figures, *, min_film, e_limits, skirt_length_m, land_area_m2):
    """
    Return why a trial step's Figures are not physical ('' when they are).

    land_area_m2: area of both lands (the whole skirt), which bounds the loads.
    A NaN or inf anywhere in the pressures, fill or film reaches the load sums or
    the friction, so checking those scalars covers the fields. The pressures are
    >= 0 by the active set's complementarity (benchmarks/sweep_designs.py checks
    it independently).
    """
    if not all(map(math.isfinite, figures)):
        return 'non-finite state'
    if figures.moft_m < min_film:
        return (f'film {figures.moft_m * 1e6:.3g} um below the bound {min_film * 1e6:.3g} um '
                '(waviness flattened)')
    e_top, e_bottom = figures.eccentricity_top_m, figures.eccentricity_bottom_m
    if abs(e_top) > e_limits[0] or abs(e_bottom) > e_limits[1]:
        return (f'eccentricity ({e_top * 1e6:.3g}, {e_bottom * 1e6:.3g}) um outside the gap '
                f'({e_limits[0] * 1e6:.3g}, {e_limits[1] * 1e6:.3g}) um')
    tilt, tilt_limit = (e_bottom - e_top) / skirt_length_m, sum(e_limits) / skirt_length_m
    if abs(tilt) > tilt_limit:
        return f'tilt {tilt:.3g} rad outside {tilt_limit:.3g} rad'
    p_max = max(figures.max_hydrodynamic_pressure_pa, figures.max_contact_pressure_pa)
    if p_max > MAX_PRESSURE_PA:
        return f'pressure {p_max / 1e6:.4g} MPa above {MAX_PRESSURE_PA / 1e6:.4g} MPa'
    load_limit = MAX_PRESSURE_PA * land_area_m2
    if not (0.0 <= figures.contact_load_n <= load_limit
            and abs(figures.normal_load_n) <= load_limit):
        return f'load {figures.normal_load_n:.4g} N out of bounds'
    u = figures.piston_speed_m_s
    if figures.contact_friction_force_n * u > 0.0:
        return 'contact friction along the sliding'
    if figures.couette_friction_force_n * u > 0.0:
        return 'film (Couette) friction along the sliding'
    return ''
