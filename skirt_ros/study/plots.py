"""
The study's PNG plots, drawn with matplotlib's Agg canvas (no pyplot, no display).

Every label uses the word of the message field with its unit. save() writes the
figure and, as a PNG text chunk 'skirt_ros.figure', a JSON description of what
was drawn (each axes' title, labels, scales, line labels and data ranges), so a
reader can check a plot without looking at it.
"""

import json

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory
import numpy as np

from skirt_ros.study import stribeck

METADATA_KEY = 'skirt_ros.figure'
DPI = 110
LABELS = {
    'crank_angle_deg': 'crank angle, crank_angle_deg [deg]',
    'viscosity_pa_s': 'viscosity, viscosity_pa_s [Pa s]',
    'oil_temperature_c': 'oil temperature, oil_temperature_c [degC]',
    'moft_m': 'minimum film thickness, moft_m [m]',
    'max_hydrodynamic_pressure_pa':
        'maximum hydrodynamic pressure, max_hydrodynamic_pressure_pa [Pa]',
    'friction_force_n': 'friction force, friction_force_n [N]',
    'power_loss_w': 'power loss, power_loss_w [W]',
    'eccentricity_top_m': 'eccentricity at the skirt top, eccentricity_top_m [m]',
    'eccentricity_bottom_m': 'eccentricity at the skirt bottom, eccentricity_bottom_m [m]',
    'stribeck_number': 'Stribeck number, stribeck_number [-]',
    'friction_coefficient': 'effective friction coefficient, friction_coefficient [-]',
    'boundary_friction_coefficient':
        'boundary friction coefficient, boundary_friction_coefficient [-]',
    'fmep_pa': 'friction mean effective pressure, fmep_pa [Pa]',
    'theta_rad': 'circumferential position, theta_rad [rad]',
    'axial_position_m': 'axial position from the skirt top, axial_position_m [m]',
    'film_thickness_m': 'film thickness, film_thickness_m [m]',
    'fill_fraction': 'fill fraction, fill_fraction [-]',
}
SHORT_LABELS = {'axial_position_m': 'axial position, axial_position_m [m]'}
# File stem -> the series drawn against crank angle, one axes each.
CRANK_ANGLE_FIGURES = {
    'viscosity_temperature': ('viscosity_pa_s', 'oil_temperature_c'),
    'moft': ('moft_m',),
    'max_hydrodynamic_pressure': ('max_hydrodynamic_pressure_pa',),
    'friction_force': ('friction_force_n',),
    'power_loss': ('power_loss_w',),
    'eccentricities': ('eccentricity_top_m', 'eccentricity_bottom_m'),
}
REGIME_COLOURS = {'boundary': '#d62728', 'mixed': '#ff7f0e', 'hydrodynamic': '#2ca02c'}


def wrapped(label, width=34):
    """Break a long label after its readable prefix: 'prefix,' over 'name [unit]'."""
    return label.replace(', ', ',\n', 1) if len(label) > width else label


def new_figure(width_in, height_in):
    """Return a Figure on an Agg canvas."""
    fig = Figure(figsize=(width_in, height_in), layout='constrained')
    FigureCanvasAgg(fig)
    return fig


def _range(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return [float(values.min()), float(values.max())] if values.size else [None, None]


def describe(fig):
    """
    Return a plain-data description of what fig shows.

    Per axes: title, labels, scales, the label of every line with its number of
    points and x and y ranges, and the value range of every mesh (pcolormesh).
    """
    return {'suptitle': fig.get_suptitle(),
            'axes': [{'title': ax.get_title(), 'xlabel': ax.get_xlabel(),
                      'ylabel': ax.get_ylabel(), 'xscale': ax.get_xscale(),
                      'yscale': ax.get_yscale(),
                      'lines': [line.get_label() for line in ax.get_lines()],
                      'line_data': [{'n': len(line.get_xdata()),
                                     'x': _range(line.get_xdata()),
                                     'y': _range(line.get_ydata())}
                                    for line in ax.get_lines()],
                      'meshes': [_range(c.get_array()) for c in ax.collections],
                      'texts': [t.get_text() for t in ax.texts]}
                     for ax in fig.axes]}


def save(fig, path):
    """Write fig as a PNG with its description in the text chunk METADATA_KEY."""
    fig.savefig(path, dpi=DPI, metadata={METADATA_KEY: json.dumps(describe(fig))})


def crank_angle_figure(names, curves, title=''):
    """
    Return a figure of the series names against crank angle, one axes per name.

    curves is [(label, series dict)], one line per entry in each axes.
    """
    fig = new_figure(7.5, 2.8 * len(names) + 0.6)
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        for label, series in curves:
            ax.plot(series['crank_angle_deg'], series[name], label=label)
        ax.set_ylabel(wrapped(LABELS[name]))
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize='small')
    axes[-1].set_xlabel(LABELS['crank_angle_deg'])
    axes[-1].set_xlim(0.0, 720.0)
    axes[-1].set_xticks(np.arange(0.0, 721.0, 90.0))
    if title:
        fig.suptitle(title)
    return fig


def nearest_step(crank_angle_deg, target_deg):
    """Return the index of the step nearest to target_deg on the 720 deg circle."""
    phi = np.asarray(crank_angle_deg, dtype=float)
    distance = np.abs((phi - float(target_deg) + 360.0) % 720.0 - 360.0)
    return int(np.argmin(distance))


def _land_slices(theta_rad):
    """Split the columns at the gap between the thrust and anti-thrust lands."""
    gaps = np.diff(theta_rad)
    cut = int(np.argmax(gaps)) + 1
    return slice(0, cut), slice(cut, theta_rad.size)


def snapshot_figure(target_deg, snapshots):
    """
    Return a figure of film thickness and fill fraction at one crank angle.

    snapshots is [(label, fields dict, step index)]; one row of axes per entry,
    columns film_thickness_m and fill_fraction with one colour scale per column.
    """
    names = ('film_thickness_m', 'fill_fraction')
    fig = new_figure(10.0, 2.4 * len(snapshots) + 1.0)
    axes = fig.subplots(len(snapshots), 2, squeeze=False)
    limits = {}
    for name in names:
        values = np.concatenate([f[name][k].ravel() for _, f, k in snapshots])
        limits[name] = (float(values.min()), float(values.max()))
    if limits['fill_fraction'][0] == limits['fill_fraction'][1]:
        limits['fill_fraction'] = (0.0, 1.0)
    for row, (label, fields, k) in enumerate(snapshots):
        theta, y = fields['theta_rad'], fields['axial_position_m']
        for col, name in enumerate(names):
            ax = axes[row, col]
            for land in _land_slices(theta):
                mesh = ax.pcolormesh(theta[land], y, fields[name][k][:, land],
                                     shading='nearest', vmin=limits[name][0],
                                     vmax=limits[name][1], cmap='viridis')
            ax.set_xlim(theta[0], theta[-1])
            ax.invert_yaxis()  # skirt top (y = 0) at the top
            ax.set_title(f'{label}: {name}', fontsize='medium')
            if row == len(snapshots) - 1:
                ax.set_xlabel(LABELS['theta_rad'])
            if col == 0:
                ax.set_ylabel(SHORT_LABELS['axial_position_m'])
            if row == 0:
                fig.colorbar(mesh, ax=axes[:, col], label=LABELS[name])
    steps = sorted({float(f['crank_angle_deg'][k]) for _, f, k in snapshots})
    shown = ', '.join(f'{s:g}' for s in steps)
    note = '' if steps == [float(target_deg)] else f' (nearest step: {shown})'
    fig.suptitle(f'film fields at crank_angle_deg = {target_deg:g}{note}; '
                 'thrust land left, anti-thrust land right')
    return fig


def stribeck_figure(curves, edges, cf):
    """
    Return the effective friction coefficient against the Stribeck number, log x axis.

    curves is [(label, stribeck_number, friction_coefficient)] of plottable steps;
    the regime bands between the edges (see stribeck.band_edges) are shaded.
    """
    fig = new_figure(7.5, 4.8)
    ax = fig.subplots()
    xs = np.concatenate([c[1] for c in curves])
    x_min, x_max = float(xs.min()) / 2.0, float(xs.max()) * 2.0
    top = blended_transform_factory(ax.transData, ax.transAxes)
    for name, left, right in stribeck.bands(edges, x_min, x_max):
        ax.axvspan(left, right, color=REGIME_COLOURS[name], alpha=0.12, lw=0)
        ax.text(np.sqrt(left * right), 0.97, name, transform=top, ha='center', va='top',
                fontsize='small', color=REGIME_COLOURS[name])
    for label, s, f in curves:
        ax.plot(s, f, marker='o', markersize=3, linestyle='none', label=label)
    ax.set_xscale('log')
    ax.set_xlim(x_min, x_max)
    ax.set_xlabel(LABELS['stribeck_number'])
    ax.set_ylabel(LABELS['friction_coefficient'])
    ax.set_title(f'last cycle, every step with U != 0; boundary_friction_coefficient = {cf:g}',
                 fontsize='medium')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(loc='center right', fontsize='small')
    return fig


def cf_figure(curves):
    """Return FMEP against the boundary friction coefficient; curves = [(label, cf, fmep)]."""
    fig = new_figure(7.0, 4.5)
    ax = fig.subplots()
    for label, cf, fmep in curves:
        ax.plot(cf, fmep, marker='o', label=label)
    ax.set_xlabel(LABELS['boundary_friction_coefficient'])
    ax.set_ylabel(LABELS['fmep_pa'])
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    return fig
