"""
The paper's Table 3 trends and text claims, each checked with the number behind it.

Every check is a function of the per-oil study results (last-cycle series, film
fields, cycle summaries); it returns a Claim: what the paper says, what we get,
and whether that holds. `skirt study paper` prints and tables them, docs/PAPER.md
quotes them, and test/core/test_paper_claims.py asserts them on a coarse grid.
"""

from dataclasses import dataclass

import numpy as np

from skirt_ros.study.table3 import PAPER_EXPANSION_PEAK_PA, PAPER_SAE50_TO_SAE20

OILS_BY_VISCOSITY = ('SAE-20', 'SAE-30', 'SAE-50')
# The text: contact occurs mainly at 360-400 deg.
CONTACT_WINDOW_DEG = (360.0, 400.0)
EXPANSION_DEG = (360.0, 540.0)
# Cavitation snapshots of the paper's Figs. 10-13.
CAVITATION_ANGLES_DEG = {345.0: 'anti-thrust', 560.0: 'thrust'}


@dataclass
class Claim:
    """One claim of the paper: its text, our number(s) as text, and whether it holds."""

    name: str
    paper: str
    ours: str
    holds: bool


def _monotone(values, rising):
    steps = np.diff(values)
    return bool(np.all(steps > 0) if rising else np.all(steps < 0))


def _in_window(phi, window):
    return (phi >= window[0]) & (phi <= window[1])


def trend_claims(summaries):
    """Table 3's three trends: with viscosity MOFT rises, p_max falls, power rises."""
    oils = [o for o in OILS_BY_VISCOSITY if o in summaries]
    out = []
    for name, text, rising, unit, factor in (
            ('min_moft_m', 'MOFT rises with viscosity', True, 'µm', 1e6),
            ('max_hydrodynamic_pressure_pa', 'maximum pressure falls with viscosity', False,
             'MPa', 1e-6),
            ('mean_power_loss_w', 'power loss rises with viscosity', True, 'W', 1.0)):
        values = [float(summaries[o][name]) for o in oils]
        ours = ' → '.join(f'{v * factor:.3g}' for v in values) + f' {unit}'
        out.append(Claim(f'trend {name}', text, ours, _monotone(values, rising)))
    return out


def expansion_peak_claim(series):
    """Check the maximum hydrodynamic pressure during expansion: about 31, 17 and 12 MPa."""
    ours, paper = [], []
    for oil in OILS_BY_VISCOSITY:
        if oil not in series:
            continue
        s = series[oil]
        window = _in_window(s['crank_angle_deg'], EXPANSION_DEG)
        ours.append(float(np.max(s['max_hydrodynamic_pressure_pa'][window])))
        paper.append(PAPER_EXPANSION_PEAK_PA[oil])
    errors = [(o - p) / p for o, p in zip(ours, paper)]
    text = ', '.join(f'{o / 1e6:.1f} ({100 * e:+.0f} %)' for o, e in zip(ours, errors))
    return Claim('expansion peak pressure', 'about 31, 17, 12 MPa during expansion',
                 text + ' MPa', _monotone(ours, rising=False) and max(map(abs, errors)) <= 0.25)


def sae50_to_sae20_claims(summaries):
    """SAE-50 -> SAE-20: MOFT about -20 %, friction about -40 %, p_max about +50 %."""
    out = []
    for name, label in (('min_moft_m', 'MOFT'), ('mean_power_loss_w', 'skirt friction'),
                        ('max_hydrodynamic_pressure_pa', 'maximum pressure')):
        change = float(summaries['SAE-20'][name]) / float(summaries['SAE-50'][name]) - 1.0
        paper = PAPER_SAE50_TO_SAE20[name]
        # Holds when the sign is right and the size within half of the paper's.
        holds = np.sign(change) == np.sign(paper) and abs(change - paper) <= 0.5 * abs(paper)
        out.append(Claim(f'SAE-50 to SAE-20 {name}', f'{label} about {100 * paper:+.0f} %',
                         f'{100 * change:+.0f} %', bool(holds)))
    return out


def contact_share(s, window=None):
    """Share of the cycle's friction work done by the contact, inside window or overall."""
    phi = s['crank_angle_deg']
    keep = np.ones(phi.size, bool) if window is None else _in_window(phi, window)
    speed = np.abs(s['piston_speed_m_s'])
    contact = np.abs(s['contact_friction_force_n']) * speed
    total = np.abs(s['friction_force_n']) * speed
    return float(np.sum(contact[keep]) / np.sum(total)) if np.sum(total) > 0 else 0.0


def contact_claims(series, wave_height_m):
    """Contact mainly at 360-400 deg, where MOFT < Omega; hydrodynamics dominate elsewhere."""
    out = []
    for oil in OILS_BY_VISCOSITY:
        if oil not in series:
            continue
        s = series[oil]
        phi, load = s['crank_angle_deg'], s['contact_load_n']
        window = _in_window(phi, CONTACT_WINDOW_DEG)
        in_window = float(np.sum(load[window]) / np.sum(load)) if np.sum(load) > 0 else 1.0
        below = s['moft_m'] < wave_height_m
        # A difference of two sums of non-negative work: -1e-17 when all of it is inside.
        outside = max(0.0, contact_share(s) - contact_share(s, CONTACT_WINDOW_DEG))
        holds = in_window >= 0.5 and (not below.any() or bool(below[window].any())) and \
            outside < 0.5
        out.append(Claim(
            f'contact {oil}', 'contact mainly at 360-400° (MOFT < Ω there); '
            'hydrodynamic force dominates elsewhere',
            f'{100 * in_window:.0f} % of the contact load at 360-400°; MOFT < Ω at '
            f'{int(below.sum())} steps, {int(below[window].sum())} of them there; contact '
            f'friction {100 * contact_share(s):.0f} % of the friction work '
            f'({100 * outside:.0f} % outside 360-400°)', bool(holds)))
    return out


def viscosity_ratio_claim(series):
    """Viscosity varies about x2 between TDC and BDC (max/min over the cycle)."""
    ratios = {oil: float(np.max(s['viscosity_pa_s']) / np.min(s['viscosity_pa_s']))
              for oil, s in series.items()}
    text = ', '.join(f'{oil} × {r:.2f}' for oil, r in ratios.items())
    return Claim('viscosity ratio', 'viscosity varies about × 2 between TDC and BDC', text,
                 all(1.7 <= r <= 2.3 for r in ratios.values()))


def cavitated_share(fields, step, land):
    """Cavitated share (fill fraction < 1) of one land's nodes at one step."""
    fill = fields['fill_fraction'][step]
    half = fill.shape[1] // 2
    part = fill[:, :half] if land == 'thrust' else fill[:, half:]
    return float(np.mean(part < 1.0 - 1e-9))


def nearest(phi, target):
    """Index of the step nearest to target on the 720 deg circle."""
    return int(np.argmin(np.abs((np.asarray(phi) - target + 360.0) % 720.0 - 360.0)))


def cavitation_side_claims(fields):
    """At 345 deg the cavitated zone is on the anti-thrust side, at 560 deg on the thrust side."""
    out = []
    for angle, side in CAVITATION_ANGLES_DEG.items():
        other = 'thrust' if side == 'anti-thrust' else 'anti-thrust'
        parts = []
        holds = True
        for oil, f in fields.items():
            k = nearest(f['crank_angle_deg'], angle)
            here, there = cavitated_share(f, k, side), cavitated_share(f, k, other)
            parts.append(f'{oil} {100 * here:.0f} % of the {side} land, {100 * there:.0f} % '
                         f'of the {other}')
            holds = holds and here > there
        out.append(Claim(f'cavitation at {angle:g} deg', f'cavitated zone on the {side} side',
                         '; '.join(parts), holds))
    return out


def cavitation_viscosity_claim(fields):
    """Check that the cavitated zone shrinks as viscosity rises (SAE-20 to SAE-30, Fig. 14)."""
    shares = {}
    for oil in ('SAE-20', 'SAE-30'):
        f = fields[oil]
        shares[oil] = [cavitated_share(f, nearest(f['crank_angle_deg'], a), side)
                       for a, side in CAVITATION_ANGLES_DEG.items()]
    text = '; '.join(f'{a:g}°: SAE-20 {100 * s20:.0f} %, SAE-30 {100 * s30:.0f} %'
                     for a, s20, s30 in zip(CAVITATION_ANGLES_DEG, shares['SAE-20'],
                                            shares['SAE-30']))
    holds = all(s30 <= s20 for s20, s30 in zip(shares['SAE-20'], shares['SAE-30']))
    return Claim('cavitation against viscosity', 'cavitated zone smaller for SAE-30 than '
                 'SAE-20', text + ' of the cavitated land', holds)


def periodic_claim(cycles_run, converged):
    """With 5 deg steps the solution converges in 4-5 cycles."""
    text = ', '.join(f'{oil} {n}' + ('' if converged[oil] else ' (not periodic)')
                     for oil, n in cycles_run.items())
    return Claim('cycles to periodic', 'converges in 4-5 cycles', text + ' cycles',
                 all(converged.values()) and max(cycles_run.values()) <= 6)


def all_claims(summaries, series, fields, cycles_run, converged, wave_height_m):
    """Return every Claim for the three paper oils."""
    return (trend_claims(summaries) + [expansion_peak_claim(series)]
            + sae50_to_sae20_claims(summaries) + contact_claims(series, wave_height_m)
            + [viscosity_ratio_claim(series)] + cavitation_side_claims(fields)
            + [cavitation_viscosity_claim(fields), periodic_claim(cycles_run, converged)])
