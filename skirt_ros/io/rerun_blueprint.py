"""Default Rerun layout: telemetry plots, film-field images, 3-D skirt and cycle summaries."""

import rerun.blueprint as rrb

from skirt_ros.core.results import FIELD_ARRAY_NAMES

# Entity roots shared with rerun_sink: one name per idea, the message field names below them.
STATE_ROOT = 'state'
FILM_ROOT = 'film'
SKIRT_MESH_PATH = 'skirt/surface'
CYCLE_ROOT = 'cycle_summary'
CYCLE_LOG_PATH = 'cycle_summary/log'

# (view name, state fields plotted together); the name carries the unit.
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
CYCLE_PLOTS = (
    ('fmep [Pa]', ('fmep_pa',)),
    ('mean power loss [W]', ('mean_power_loss_w',)),
    ('min moft per cycle [m]', ('min_moft_m',)),
    ('periodic residual [-]', ('periodic_residual',)),
)


def field_view_name(name, value_range):
    """Title of a field image view: the field name and its fixed colour range."""
    return f'{name} [{value_range[0]:.3g} .. {value_range[1]:.3g}]'


def _plot(name, root, fields):
    # A lone series is named by the view title; its legend would only hide the curve.
    legend = rrb.PlotLegend(visible=len(fields) > 1, corner='RightBottom')
    return rrb.TimeSeriesView(name=name, origin=f'/{root}', plot_legend=legend,
                              contents=[f'/{root}/{f}' for f in fields])


def default_blueprint(value_ranges, timeline='crank_angle'):
    """Telemetry on the left, film images and 3-D skirt in the middle, cycles on the right."""
    telemetry = rrb.Vertical(*[_plot(n, STATE_ROOT, f) for n, f in TELEMETRY_PLOTS])
    images = [rrb.Spatial2DView(name=field_view_name(n, value_ranges[n]),
                                origin=f'/{FILM_ROOT}/{n}')
              for n in FIELD_ARRAY_NAMES]
    skirt = rrb.Spatial3DView(name='skirt surface: hydrodynamic_pressure_pa',
                              origin='/skirt')
    cycles = rrb.Vertical(
        *[_plot(n, CYCLE_ROOT, f) for n, f in CYCLE_PLOTS],
        rrb.TextLogView(name='cycle summaries', origin=f'/{CYCLE_LOG_PATH}'))
    layout = rrb.Horizontal(telemetry, rrb.Grid(*images, skirt, grid_columns=2), cycles,
                            column_shares=[2, 3, 1])
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=timeline), collapse_panels=True)
