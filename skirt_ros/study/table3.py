"""
The paper's Table 3 and the text's numbers, and how far a result is from them.

Kellaci et al. (2010), Table 3: per oil, the minimum oil film thickness, the maximum
hydrodynamic pressure and the mean friction power loss over the cycle (1000 rpm,
C_f = 0.15). The text adds the maximum pressure during expansion and the changes
from SAE-50 to SAE-20 (docs/PAPER.md quotes them).
"""

# Table 3, in SI: (min_moft_m, max_hydrodynamic_pressure_pa, mean_power_loss_w).
FIGURES = ('min_moft_m', 'max_hydrodynamic_pressure_pa', 'mean_power_loss_w')
PAPER_TABLE3 = {
    'SAE-20': {'min_moft_m': 1.45e-6, 'max_hydrodynamic_pressure_pa': 24.01e6,
               'mean_power_loss_w': 22.5},
    'SAE-30': {'min_moft_m': 1.71e-6, 'max_hydrodynamic_pressure_pa': 16.06e6,
               'mean_power_loss_w': 33.8},
    'SAE-50': {'min_moft_m': 1.79e-6, 'max_hydrodynamic_pressure_pa': 12.35e6,
               'mean_power_loss_w': 57.6},
}
PAPER_OILS = tuple(PAPER_TABLE3)
# The text: the maximum hydrodynamic pressure during expansion (360-540 deg), Pa.
PAPER_EXPANSION_PEAK_PA = {'SAE-20': 31e6, 'SAE-30': 17e6, 'SAE-50': 12e6}
# The text: going from SAE-50 to SAE-20 changes MOFT, skirt friction and maximum
# pressure by about these fractions.
PAPER_SAE50_TO_SAE20 = {'min_moft_m': -0.20, 'mean_power_loss_w': -0.40,
                        'max_hydrodynamic_pressure_pa': +0.50}
# The goal of issue 13: every Table 3 figure within this fraction of the paper.
GOAL_FRACTION = 0.25
# Units of the printed side-by-side table: SI value times the factor.
DISPLAY = {'min_moft_m': ('MOFT', 'µm', 1e6),
           'max_hydrodynamic_pressure_pa': ('max. hydrodynamic pressure', 'MPa', 1e-6),
           'mean_power_loss_w': ('mean power loss', 'W', 1.0)}


def relative_error(ours, paper):
    """Return (ours - paper) / paper."""
    return (float(ours) - float(paper)) / float(paper)


def side_by_side(summaries):
    """
    Return one row per oil and figure: paper, ours, relative error, within the goal.

    summaries maps an oil name to its last-cycle summary (a dict with FIGURES keys);
    oils the paper does not tabulate are skipped.
    """
    rows = []
    for oil, summary in summaries.items():
        if oil not in PAPER_TABLE3:
            continue
        for name in FIGURES:
            paper, ours = PAPER_TABLE3[oil][name], float(summary[name])
            error = relative_error(ours, paper)
            rows.append({'oil': oil, 'figure': name, 'paper': paper, 'ours': ours,
                         'relative_error': error, 'within_goal': abs(error) <= GOAL_FRACTION})
    return rows


def markdown_table(rows):
    """Return the side-by-side rows as a Markdown table in display units."""
    lines = ['| oil | figure | paper | ours | off |', '|---|---|---:|---:|---:|']
    for r in rows:
        label, unit, factor = DISPLAY[r['figure']]
        mark = '' if r['within_goal'] else ' ✗'
        lines.append(f"| {r['oil']} | {label}, {unit} | {r['paper'] * factor:.3g} | "
                     f"{r['ours'] * factor:.3g} | {100 * r['relative_error']:+.0f} %{mark} |")
    return '\n'.join(lines)
