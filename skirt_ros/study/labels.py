"""
Plot labels of the study: a readable name and an engineering unit for every series.

The code and the files keep SI names and values (moft_m, fmep_pa); a plot shows the
same quantity in the unit a tribologist reads (µm, MPa, kPa, mPa s), so each name
maps to its label and to the factor from the SI value to that unit. case_title names
the case a figure shows: oil, engine speed, C_f, grid and skirt model.
"""

import math

# name -> (label with its unit, factor from the SI value to that unit)
QUANTITIES = {
    'crank_angle_deg': ('crank angle [deg]', 1.0),
    'viscosity_pa_s': ('oil viscosity at low shear [mPa·s]', 1e3),
    'film_viscosity_pa_s': ('oil viscosity at the MOFT shear rate [mPa·s]', 1e3),
    'film_shear_rate_1_s': ('Couette shear rate |U|/MOFT [1/s]', 1.0),
    'oil_temperature_c': ('oil film temperature [°C]', 1.0),
    'moft_m': ('minimum oil film thickness [µm]', 1e6),
    'max_hydrodynamic_pressure_pa': ('maximum hydrodynamic pressure [MPa]', 1e-6),
    'max_contact_pressure_pa': ('maximum contact pressure [MPa]', 1e-6),
    'contact_load_n': ('contact load [N]', 1.0),
    'friction_force_n': ('friction force [N]', 1.0),
    'power_loss_w': ('friction power loss [W]', 1.0),
    'eccentricity_top_m': ('eccentricity of the skirt top e_t [µm]', 1e6),
    'eccentricity_bottom_m': ('eccentricity of the skirt bottom e_b [µm]', 1e6),
    'stribeck_number': ('Stribeck number μ|U|/(wL) [–]', 1.0),
    'friction_coefficient': ('effective friction coefficient |F_f|/W [–]', 1.0),
    'boundary_friction_coefficient': ('boundary friction coefficient C_f [–]', 1.0),
    'fmep_pa': ('friction mean effective pressure [kPa]', 1e-3),
    'theta_rad': ('circumferential position θ from the thrust axis [deg]',
                  180.0 / math.pi),
    'axial_position_m': ('axial position from the skirt top [mm]', 1e3),
    'film_thickness_m': ('film thickness h [µm]', 1e6),
    'fill_fraction': ('oil fill fraction r/h [–]', 1.0),
    'cylinder_pressure_pa': ('cylinder pressure [MPa]', 1e-6),
}
LABELS = {name: label for name, (label, _) in QUANTITIES.items()}
SCALES = {name: scale for name, (_, scale) in QUANTITIES.items()}


def scaled(name, values):
    """Return SI values of the series name in its plot unit."""
    return SCALES[name] * values


def case_title(flat, oils=None, with_cf=True):
    """
    Return the one-line name of a case from its flat configuration.

    e.g. 'SAE-20, SAE-50 · 1000 rpm · C_f = 0.15 · grid 30 × 16 · elastic skirt, 16 load
    modes' (the elastic basis named as load_basis.describe_skirt names it);
    oils (a list of names) replaces the configuration's own oil.name; with_cf = False
    leaves C_f out (a figure that varies it).
    """
    oil = ', '.join(oils) if oils else flat['oil.name']
    load_modes = flat.get('elastic.load_modes', 0)
    skirt = ('rigid skirt' if not flat['elastic.enabled'] else
             f'elastic skirt, {load_modes} load modes' if load_modes > 0 else
             'elastic skirt, eigenmodes')
    cf = f'C_f = {flat["contact.boundary_friction_coefficient"]:g} · ' if with_cf else ''
    return (f'{oil} · {flat["engine.speed_rpm"]:g} rpm · {cf}'
            f'grid {flat["grid.n_axial"]} × {2 * flat["grid.n_circumferential"]} · {skirt}')
