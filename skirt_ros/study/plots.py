"""
The study's plots, drawn with matplotlib's Agg canvas (no pyplot, no display).

Every axis shows a readable quantity in an engineering unit (study/labels.py), every
figure names its case in the title, and legends sit outside the axes, off the data.
save() writes a 300 dpi PNG and an SVG beside it; both carry a JSON description of
what was drawn (each axes' title, labels, scales, line labels and data ranges, in the
plotted units): the PNG in its text chunk 'skirt_ros.figure', the SVG in its
Description, so a reader can check a plot without looking at it.
"""

import json
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory
import numpy as np

from skirt_ros.study import stribeck
from skirt_ros.study.labels import LABELS
from skirt_ros.study.labels import scaled
from skirt_ros.study.table3 import DISPLAY
from skirt_ros.study.table3 import FIGURES

METADATA_KEY = 'skirt_ros.figure'
DPI = 300
VECTOR_SUFFIX = '.svg'
# File stem -> the series drawn against crank angle, one axes each.
CRANK_ANGLE_FIGURES = {
    'viscosity_temperature': ('viscosity_pa_s', 'oil_temperature_c'),
    'film_viscosity': ('viscosity_pa_s', 'film_viscosity_pa_s', 'film_shear_rate_1_s'),
    'moft': ('moft_m',),
    'max_hydrodynamic_pressure': ('max_hydrodynamic_pressure_pa',),
    'friction_force': ('friction_force_n',),
    'power_loss': ('power_loss_w',),
    'eccentricities': ('eccentricity_top_m', 'eccentricity_bottom_m'),
}
# Series drawn on a log axis (they span decades; zero, at the dead centres, is not drawn).
LOG_SCALE = ('film_shear_rate_1_s',)
REGIME_COLOURS = {'boundary': '#d62728', 'mixed': '#ff7f0e', 'hydrodynamic': '#2ca02c'}


def wrapped(label, width=34):
    """Break a long label before its unit: 'name' over '[unit]'."""
    return label.replace(' [', '\n[', 1) if len(label) > width else label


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
    points and x and y ranges, the value range of every mesh (pcolormesh) and whether
    the axes hold a legend; per figure: its title and the labels of its own legends
    (drawn outside the axes).
    """
    return {'suptitle': fig.get_suptitle(),
            'legends': [[t.get_text() for t in legend.get_texts()] for legend in fig.legends],
            'axes': [{'title': ax.get_title(), 'xlabel': ax.get_xlabel(),
                      'ylabel': ax.get_ylabel(), 'xscale': ax.get_xscale(),
                      'yscale': ax.get_yscale(),
                      'lines': [line.get_label() for line in ax.get_lines()],
                      'line_data': [{'n': len(line.get_xdata()),
                                     'x': _range(line.get_xdata()),
                                     'y': _range(line.get_ydata())}
                                    for line in ax.get_lines()],
                      'meshes': [_range(c.get_array()) for c in ax.collections],
                      'texts': [t.get_text() for t in ax.texts],
                      'legend_inside': ax.get_legend() is not None}
                     for ax in fig.axes]}


def save(fig, path):
    """
    Write fig as a 300 dpi PNG at path and an SVG beside it; return both paths.

    Both carry describe(fig) as JSON: the PNG in its text chunk METADATA_KEY, the
    SVG in its Description.
    """
    path = Path(path)
    text = json.dumps(describe(fig))
    vector = path.with_suffix(VECTOR_SUFFIX)
    fig.savefig(path, dpi=DPI, metadata={METADATA_KEY: text})
    # The PNG's draw has laid the figure out; the SVG keeps that layout instead of
    # solving the constrained layout again (a third of the time of saving a figure).
    fig.set_layout_engine('none')
    fig.savefig(vector, metadata={'Description': text, 'Date': None})
    return [path, vector]


def render(builder, args, path):
    """Draw builder(*args) and save it (save); return both paths. A unit of FigureJobs."""
    return save(builder(*args), path)


class FigureJobs:
    """
    A study's figures, drawn and saved together: on a StudyPool's workers when given one.

    Each figure is independent, and together they cost more than the cases of the
    oils study (docs/STUDY.md, "How long it takes here"): they run in parallel.
    """

    def __init__(self):
        """Start with no figures."""
        self._jobs = []

    def add(self, builder, args, path):
        """Queue builder(*args) for path; return the two paths it will write."""
        path = Path(path)
        self._jobs.append((builder, tuple(args), path))
        return [path, path.with_suffix(VECTOR_SUFFIX)]

    def run(self, pool=None):
        """Draw and save every queued figure: on pool (execute.StudyPool) if given."""
        jobs, self._jobs = self._jobs, []
        # Field snapshots first: each costs about 4 line figures, and two left for last
        # would keep one worker busy after the other is done.
        jobs.sort(key=lambda job: job[0] is not snapshot_figure)
        if pool is None or len(jobs) < 2:
            for job in jobs:
                render(*job)
            return
        futures = [pool.submit(render, *job) for job in jobs]
        for future in futures:
            future.result()


def outside_legend(fig):
    """Put one legend of the first axes' lines right of the axes, outside the data."""
    handles, labels = fig.axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc='outside right center', fontsize='small',
                   frameon=False)


def crank_angle_figure(names, curves, title=''):
    """
    Return a figure of the series names against crank angle, one axes per name.

    curves is [(label, series dict)], one line per entry in each axes; the values
    are drawn in the unit of labels.QUANTITIES.
    """
    fig = new_figure(7.5, 2.6 * len(names) + 1.0)
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        for label, series in curves:
            ax.plot(series['crank_angle_deg'], scaled(name, series[name]), label=label)
        ax.set_ylabel(wrapped(LABELS[name]))
        if name in LOG_SCALE:
            ax.set_yscale('log')
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(LABELS['crank_angle_deg'])
    axes[-1].set_xlim(0.0, 720.0)
    axes[-1].set_xticks(np.arange(0.0, 721.0, 90.0))
    if title:
        fig.suptitle(title, fontsize='medium')
    outside_legend(fig)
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


SNAPSHOT_TITLES = {'film_thickness_m': 'film thickness h', 'fill_fraction': 'fill fraction r/h'}


def snapshot_figure(target_deg, snapshots, title=''):
    """
    Return a figure of film thickness and fill fraction at one crank angle.

    snapshots is [(label, fields dict, step index)]; one row of axes per entry,
    columns film_thickness_m (µm) and fill_fraction with one colour scale per column;
    theta in degrees, the axial position in mm.
    """
    names = ('film_thickness_m', 'fill_fraction')
    fig = new_figure(10.0, 2.4 * len(snapshots) + 1.2)
    axes = fig.subplots(len(snapshots), 2, squeeze=False)
    limits = {}
    for name in names:
        values = np.concatenate([scaled(name, f[name][k]).ravel() for _, f, k in snapshots])
        limits[name] = (float(values.min()), float(values.max()))
    if limits['fill_fraction'][0] == limits['fill_fraction'][1]:
        limits['fill_fraction'] = (0.0, 1.0)
    for row, (label, fields, k) in enumerate(snapshots):
        theta = scaled('theta_rad', fields['theta_rad'])
        y = scaled('axial_position_m', fields['axial_position_m'])
        for col, name in enumerate(names):
            ax = axes[row, col]
            for land in _land_slices(theta):
                mesh = ax.pcolormesh(theta[land], y, scaled(name, fields[name][k][:, land]),
                                     shading='nearest', vmin=limits[name][0],
                                     vmax=limits[name][1], cmap='viridis',
                                     # one image in the SVG, not a path per cell: a
                                     # third of the figure's time (axes stay vector)
                                     rasterized=True)
            ax.set_xlim(theta[0], theta[-1])
            ax.invert_yaxis()  # skirt top (y = 0) at the top
            ax.set_title(f'{label}: {SNAPSHOT_TITLES[name]}', fontsize='medium')
            if row == len(snapshots) - 1:
                ax.set_xlabel(wrapped(LABELS['theta_rad'], 40))
            if col == 0:
                ax.set_ylabel(wrapped(LABELS['axial_position_m']))
            if row == 0:
                fig.colorbar(mesh, ax=axes[:, col], label=LABELS[name])
    steps = sorted({float(f['crank_angle_deg'][k]) for _, f, k in snapshots})
    shown = ', '.join(f'{s:g}' for s in steps)
    note = '' if steps == [float(target_deg)] else f' (nearest step: {shown} deg)'
    head = f'film at {target_deg:g} deg crank angle{note}; thrust land left, anti-thrust right'
    fig.suptitle(head + (f'\n{title}' if title else ''), fontsize='medium')
    return fig


def stribeck_figure(curves, edges, title=''):
    """
    Return the effective friction coefficient against the Stribeck number, log x axis.

    curves is [(label, stribeck_number, friction_coefficient)] of plottable steps;
    the regime bands between the edges (see stribeck.band_edges) are shaded.
    """
    fig = new_figure(7.5, 5.2)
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
    fig.suptitle('Stribeck curve, last cycle, every step with U ≠ 0'
                 + (f'\n{title}' if title else ''), fontsize='medium')
    ax.grid(True, which='both', alpha=0.3)
    outside_legend(fig)
    return fig


def cf_figure(curves, title=''):
    """Return FMEP (kPa) against the boundary friction coefficient; curves: (label, cf, fmep)."""
    fig = new_figure(7.0, 4.8)
    ax = fig.subplots()
    for label, cf, fmep in curves:
        ax.plot(cf, scaled('fmep_pa', np.asarray(fmep, dtype=float)), marker='o', label=label)
    ax.set_xlabel(LABELS['boundary_friction_coefficient'])
    ax.set_ylabel(LABELS['fmep_pa'])
    ax.grid(True, alpha=0.3)
    fig.suptitle('skirt FMEP against the boundary friction coefficient C_f'
                 + (f'\n{title}' if title else ''), fontsize='medium')
    outside_legend(fig)
    return fig


END_COLOURS = {'low': '#1f77b4', 'high': '#d62728'}


def tornado_figure(rows, oils, inputs, title=''):
    """
    Return the tornado plot: the change of each Table 3 figure at each end of each input.

    rows are study.sensitivity.sensitivity_rows; one axes per oil (row) and figure
    (column), one bar per input and end, in % of the value at the defaults, the
    inputs of each oil sorted by their largest effect on any figure. A run that
    diverged (row['physical'] false) has no bar; its input's label says so.
    """
    fig = new_figure(13.0, 1.0 + 0.32 * len(inputs) * len(oils) + 0.8 * len(oils))
    axes = fig.subplots(len(oils), len(FIGURES), squeeze=False, sharey='row')
    by_key = {(r['input'], r['end'], r['oil']): r for r in rows}
    for i, oil in enumerate(oils):
        change = {(name, item.name, end): by_key[(item.name, end, oil)][f'change_{name}']
                  if by_key[(item.name, end, oil)]['physical'] else np.nan
                  for name in FIGURES for item in inputs for end in ('low', 'high')}
        # One order per row: its three axes share the y labels (sharey), so each must
        # draw its bars in the order of those labels.
        spread = [np.nanmax([abs(change[(name, item.name, end)]) for name in FIGURES
                             for end in ('low', 'high')] + [0.0]) for item in inputs]
        order = np.argsort(spread)
        ys = np.arange(len(inputs))
        names = [inputs[k].name + (' (a run diverged)' if any(
            np.isnan(change[(FIGURES[0], inputs[k].name, end)]) for end in ('low', 'high'))
            else '') for k in order]
        for j, name in enumerate(FIGURES):
            ax = axes[i, j]
            for end, offset in (('low', -0.18), ('high', 0.18)):
                values = [100.0 * change[(name, inputs[k].name, end)] for k in order]
                ax.barh(ys + offset, np.nan_to_num(values), height=0.36,
                        color=END_COLOURS[end], label=f'{end} end of the range')
            ax.set_yticks(ys, names, fontsize='small')
            ax.axvline(0.0, color='black', lw=0.8)
            ax.grid(True, axis='x', alpha=0.3)
            ax.set_title(f'{oil}: {DISPLAY[name][0]}', fontsize='medium')
            if i == len(oils) - 1:      # the title names the figure; long labels overlap
                ax.set_xlabel('change from the defaults [%]', fontsize='small')
    fig.suptitle('sensitivity of the Table 3 figures to the open inputs'
                 + (f'\n{title}' if title else ''), fontsize='medium')
    outside_legend(fig)
    return fig
