"""
The inputs the paper leaves open, with the ends of their plausible ranges.

`skirt study sensitivity` runs every oil at the defaults and at each end of each
range here, and reports how much each Table 3 figure moves. Every end is a set of
key changes on top of the default configuration, so a case is an ordinary study
case (cached, parallel). The ranges and their sources are in docs/PAPER.md.
"""

from dataclasses import dataclass

import numpy as np

from skirt_ros.study.table3 import FIGURES


@dataclass(frozen=True)
class OpenInput:
    """One open input: a slug, a name, the key changes at its two ends, and their labels."""

    slug: str
    name: str
    low: object          # dict of key changes, or a function(flat) -> dict
    high: object
    low_label: str
    high_label: str

    def changes(self, end, flat):
        """Return the key changes of end ('low' or 'high') on top of flat."""
        spec = self.low if end == 'low' else self.high
        return spec(flat) if callable(spec) else dict(spec)


def _profile_power(power):
    """Key changes that replace the parabola by |y - y_min|^power of the same rise."""
    def changes(flat):
        length = flat['piston.skirt_length_m']
        y0 = flat['piston.profile.min_position_frac'] * length
        far = max(y0, length - y0)
        y = np.linspace(0.0, length, 41)
        q = flat['piston.profile.rise_m'] * np.abs((y - y0) / far) ** power
        return {'piston.profile.kind': 'table',
                'piston.profile.table_axial_position_m': [float(v) for v in y],
                'piston.profile.table_profile_m': [float(v) for v in q]}
    return changes


def _scaled(key, factor):
    """Key change: the default value of key times factor."""
    return lambda flat: {key: flat[key] * factor}


def _grid(factor):
    """Key changes: factor times the nodes each way (at least the 4 the grid allows)."""
    def changes(flat):
        return {'grid.n_axial': max(4, int(round(flat['grid.n_axial'] * factor))),
                'grid.n_circumferential': max(4, int(round(
                    flat['grid.n_circumferential'] * factor)))}
    return changes


OPEN_INPUTS = (
    # The default reads 37.5 deg as the gap from a land's edge to the pin axis (52.5 deg).
    OpenInput('skirt_angle', 'skirt angle reading', {'piston.skirt_angle_deg': 18.75},
              {'piston.skirt_angle_deg': 37.5}, '37.5° is the whole arc of a land (θ_s 18.75°)',
              '37.5° is the half arc of a land (θ_s 37.5°)'),
    OpenInput('profile_rise', 'profile rise', {'piston.profile.rise_m': 10e-6},
              {'piston.profile.rise_m': 25e-6}, '10 µm', '25 µm'),
    OpenInput('profile_minimum', 'profile minimum position',
              {'piston.profile.min_position_frac': 0.4},
              {'piston.profile.min_position_frac': 0.75}, '0.40 L', '0.75 L'),
    OpenInput('profile_shape', 'profile shape', _profile_power(1.5), _profile_power(4.0),
              '|y − y_min|^1.5', '|y − y_min|^4'),
    OpenInput('liner_tdc', 'liner temperature at TDC', {'thermal.liner_temperature_tdc_c': 110.0},
              {'thermal.liner_temperature_tdc_c': 180.0}, '110 °C', '180 °C'),
    OpenInput('liner_bdc', 'liner temperature at BDC', {'thermal.liner_temperature_bdc_c': 85.0},
              {'thermal.liner_temperature_bdc_c': 115.0}, '85 °C', '115 °C'),
    OpenInput('pressure_peak', 'cylinder pressure peak', {'pressure_model.heat_release_j': 600.0},
              {'pressure_model.heat_release_j': 1150.0}, '600 J: 4.05 MPa', '1150 J: 6.5 MPa'),
    OpenInput('pressure_timing', 'cylinder pressure timing',
              {'pressure_model.combustion_start_deg': 333.0},
              {'pressure_model.combustion_start_deg': 347.0}, 'peak at 368°', 'peak at 380°'),
    OpenInput('rotary_inertia', 'piston rotary inertia I_p',
              _scaled('piston.rotary_inertia_kg_m2', 0.5),
              _scaled('piston.rotary_inertia_kg_m2', 2.0), '1.5e-4 kg m²', '6e-4 kg m²'),
    OpenInput('wall_thickness', 'skirt wall thickness', {'elastic.wall_thickness_m': 0.0025},
              {'elastic.wall_thickness_m': 0.005}, '2.5 mm', '5 mm'),
    OpenInput('youngs_modulus', 'skirt Young modulus', {'elastic.youngs_modulus_pa': 6.5e10},
              {'elastic.youngs_modulus_pa': 8.0e10}, '65 GPa', '80 GPa'),
    OpenInput('contact_model', 'contact model', {'contact.model': 'general'},
              {'contact.model': 'general', 'contact.wave_length_m': 2.0e-3},
              "general correlation, E'/L_w = 1e14 Pa/m",
              "general correlation, E'/L_w = 5e13 Pa/m"),
    OpenInput('grid', 'grid', _grid(0.5), _grid(1.5), 'half the nodes each way',
              '1.5 × the nodes each way'),
)


def physical(summary, clearance_m):
    """
    Tell whether a run's figures are physical: 0 < MOFT < 10 c, p_max < 1 GPa, finite loss.

    A run outside these bounds has diverged (a stepper failure, issue 14); its
    changes are reported but not drawn.
    """
    moft, p_max = float(summary['min_moft_m']), float(summary['max_hydrodynamic_pressure_pa'])
    loss = float(summary['mean_power_loss_w'])
    return bool(0.0 < moft < 10.0 * clearance_m and 0.0 <= p_max < 1e9 and np.isfinite(loss))


def sensitivity_rows(inputs, base, ends, clearance_m, failed=()):
    """
    Return one row per input, end and oil: the Table 3 figures and their change.

    base maps oil -> last-cycle summary at the defaults; ends maps (input name,
    end, oil) -> summary, keyed by the input slug. change_<figure> is (end - base) / base.
    failed holds the keys of ends whose solver failed: their rows are not physical.
    """
    rows = []
    for item in inputs:
        for end, label in (('low', item.low_label), ('high', item.high_label)):
            for oil, reference in base.items():
                summary = ends[(item.slug, end, oil)]
                row = {'input': item.name, 'end': end, 'value': label, 'oil': oil,
                       'physical': ((item.slug, end, oil) not in failed
                                    and physical(summary, clearance_m))}
                for name in FIGURES:
                    row[name] = float(summary[name])
                    row[f'change_{name}'] = (float(summary[name]) - float(reference[name])) \
                        / float(reference[name])
                rows.append(row)
    return rows


INPUT_BY_SLUG = {item.slug: item for item in OPEN_INPUTS}
