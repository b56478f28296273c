"""
Default Rerun layout: telemetry plots, film-field images, 3-D skirt and cycle summaries.

The time panel opens on the crank-angle-in-cycle timeline (0-720 deg), where each
telemetry plot draws one line per cycle over the other; on the cumulative
crank_angle timeline the same plots run the cycles end to end.
"""

import rerun.blueprint as rrb

from skirt_ros.core.results import FIELD_ARRAY_NAMES
from skirt_ros.io.rerun_geometry import BACKGROUND

# Entity roots shared with rerun_sink: one name per idea, the message field names below them.
STATE_ROOT = 'state'
STATE_BY_CYCLE_ROOT = 'state_by_cycle'    # state_by_cycle/<field>/cycle_<n>
FILM_ROOT = 'film'
SKIRT_MESH_PATH = 'skirt/surface'
CYCLE_ROOT = 'cycle_summary'
CYCLE_CHART_ROOT = 'cycle_chart'          # one bar per cycle, in display units
CYCLE_LOG_PATH = 'cycle_summary/log'
CRANK_TIMELINE = 'crank_angle'            # cycle * 720 + crank_angle_deg, whole degrees
CRANK_IN_CYCLE_TIMELINE = 'crank_angle_in_cycle'   # crank_angle_deg, whole degrees, 0-720

# (view name, state fields plotted together); the name carries the unit. The first
# field of each is also drawn per cycle on the crank_angle_in_cycle timeline.
TELEMETRY_PLOTS = (
    ('friction force [N]', ('friction_force_n', 'hydrodynamic_friction_force_n',
                            'contact_friction_force_n')),
    ('power loss [W]', ('power_loss_w',)),
    ('minimum film thickness moft [m]', ('moft_m',)),
    ('max pressure [Pa]', ('max_hydrodynamic_pressure_pa', 'max_contact_pressure_pa')),
    ('eccentricity [m]', ('eccentricity_top_m', 'eccentricity_bottom_m')),
    ('tilt [rad]', ('tilt_rad',)),
    ('viscosity [Pa s]', ('viscosity_pa_s',)),
    ('oil temperature [degC]', ('oil_temperature_c',)),
)
OVERLAID_FIELDS = tuple(fields[0] for _, fields in TELEMETRY_PLOTS)

# Film fields as shown: (entity name with the display unit, factor from SI, unit label).
FILM_DISPLAY = {
    'film_thickness_m': ('film_thickness_um', 1e6, 'um'),
    'hydrodynamic_pressure_pa': ('hydrodynamic_pressure_mpa', 1e-6, 'MPa'),
    'fill_fraction': ('fill_fraction', 1.0, '-'),
    'contact_pressure_pa': ('contact_pressure_mpa', 1e-6, 'MPa'),
    'elastic_deformation_m': ('elastic_deformation_um', 1e6, 'um'),
}

# Cycle summaries as bar charts: (CycleSummary field, entity name, factor from SI, title).
CYCLE_CHARTS = (
    ('fmep_pa', 'fmep_kpa', 1e-3, 'fmep per cycle [kPa]'),
    ('mean_power_loss_w', 'mean_power_loss_w', 1.0, 'mean power loss per cycle [W]'),
    ('min_moft_m', 'min_moft_um', 1e6, 'min moft per cycle [um]'),
    ('periodic_residual', 'periodic_residual', 1.0, 'periodic residual per cycle [-]'),
)


def film_view_name(name, value_range):
    """Title of a film view: the field, its fixed colour range and unit, in display units."""
    shown, factor, unit = FILM_DISPLAY[name]
    return f'{shown} [{value_range[0] * factor:.3g} .. {value_range[1] * factor:.3g} {unit}]'


def _plot(name, fields):
    # A legend fills these short plots and hides the curves; hovering a line names it
    # (a state field, or "cycle N" on crank_angle_in_cycle).
    legend = rrb.PlotLegend(visible=False)
    contents = [f'/{STATE_ROOT}/{f}' for f in fields]
    contents.append(f'/{STATE_BY_CYCLE_ROOT}/{fields[0]}/**')
    return rrb.TimeSeriesView(name=name, origin='/', plot_legend=legend, contents=contents)


def default_blueprint(value_ranges, timeline=CRANK_IN_CYCLE_TIMELINE, film_bounds=None,
                      skirt_eye=None):
    """
    Telemetry on the left, film images and 3-D skirt in the middle, cycles on the right.

    film_bounds: (x_range, y_range) of the film views in their mm coordinates, so
    each image, its colour scale and labels fit the panel; skirt_eye: (position,
    look_target) of the 3-D camera [m]. Both come from the grid (RerunSink).
    """
    telemetry = rrb.Vertical(*[_plot(n, f) for n, f in TELEMETRY_PLOTS])
    bounds = None
    if film_bounds is not None:
        bounds = rrb.VisualBounds2D(x_range=film_bounds[0], y_range=film_bounds[1])
    images = [rrb.Spatial2DView(name=film_view_name(n, value_ranges[n]),
                                origin=f'/{FILM_ROOT}/{FILM_DISPLAY[n][0]}',
                                visual_bounds=bounds, background=BACKGROUND)
              for n in FIELD_ARRAY_NAMES]
    eye = None
    if skirt_eye is not None:
        eye = rrb.EyeControls3D(kind='Orbital', position=skirt_eye[0],
                                look_target=skirt_eye[1], eye_up=(0.0, 0.0, 1.0))
    skirt = rrb.Spatial3DView(name='skirt surface: hydrodynamic pressure (light low, red high)',
                              origin='/skirt', eye_controls=eye, background=BACKGROUND)
    cycles = rrb.Vertical(
        *[rrb.BarChartView(name=title, origin=f'/{CYCLE_CHART_ROOT}/{entity}',
                           plot_legend=rrb.PlotLegend(visible=False))
          for _, entity, _, title in CYCLE_CHARTS],
        rrb.TextLogView(name='cycle summaries', origin=f'/{CYCLE_LOG_PATH}'))
    layout = rrb.Horizontal(telemetry, rrb.Grid(*images, skirt, grid_columns=2), cycles,
                            column_shares=[2, 3, 1])
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=timeline), collapse_panels=True)
