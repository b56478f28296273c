"""
Outputs of `skirt study sensitivity` and `skirt study paper`: tables, claims and plots.

The sensitivity report tables each open input's two ends against the defaults and
draws the tornado plot; the paper report sets Table 3 beside ours, checks the text's
claims (study/claims.py) and draws the figures the oils and Stribeck studies do not.
"""

import numpy as np

from skirt_ros.study import claims as claim_checks
from skirt_ros.study import plots, tables
from skirt_ros.study.execute import StudyError
from skirt_ros.study.labels import case_title
from skirt_ros.study.sensitivity import INPUT_BY_SLUG
from skirt_ros.study.sensitivity import sensitivity_rows
from skirt_ros.study.table3 import FIGURES
from skirt_ros.study.table3 import markdown_table
from skirt_ros.study.table3 import side_by_side

SENSITIVITY_COLUMNS = ('input', 'end', 'value', 'oil', 'physical') + FIGURES + tuple(
    f'change_{name}' for name in FIGURES)
TABLE3_COLUMNS = ('oil', 'figure', 'paper', 'ours', 'relative_error', 'within_goal')
CLAIM_COLUMNS = ('name', 'paper', 'ours', 'holds')


def _split(cases, results):
    """Return ({oil: result} of the plain cases, [(case, result)] of the others)."""
    plain, other = {}, []
    for case, result in zip(cases, results):
        if case.tags.keys() == {'oil'}:
            plain[case.tags['oil']] = result
        else:
            other.append((case, result))
    return plain, other


def write_sensitivity(out, cases, results):
    """Write sensitivity.csv, print it, and draw tornado.png; return the files."""
    plain, other = _split(cases, results)
    failed = [oil for oil, r in plain.items() if r.failure_reason]
    if failed:
        raise StudyError(f'the defaults failed for {", ".join(failed)}: ' + '; '.join(
            plain[oil].failure_reason for oil in failed))
    base = {oil: r.summary for oil, r in plain.items()}
    ends = {(c.tags['input'], c.tags['end'], c.tags['oil']): r.summary for c, r in other}
    failed_ends = {(c.tags['input'], c.tags['end'], c.tags['oil'])
                   for c, r in other if r.failure_reason}
    inputs = [INPUT_BY_SLUG[s] for s in dict.fromkeys(c.tags['input'] for c, _ in other)]
    rows = sensitivity_rows(inputs, base, ends, float(cases[0].flat['piston.radial_clearance_m']),
                            failed_ends)
    base_rows = [{'input': 'defaults', 'end': '', 'value': '', 'oil': oil, 'physical': True,
                  **{n: float(s[n]) for n in FIGURES}, **{f'change_{n}': 0.0 for n in FIGURES}}
                 for oil, s in base.items()]
    files = [out / 'sensitivity.csv']
    tables.write_csv(files[0], SENSITIVITY_COLUMNS, base_rows + rows)
    print(tables.format_table(SENSITIVITY_COLUMNS, base_rows + rows))
    title = case_title(cases[0].flat, list(base))
    files += plots.save(plots.tornado_figure(rows, list(base), inputs, title),
                        out / 'tornado.png')
    return files


def paper_claims(cases, results):
    """Return the Claims of the plain (one per oil) cases of a paper study."""
    plain, _ = _split(cases, results)
    series = {oil: r.series for oil, r in plain.items()}
    fields = {oil: dict(r.fields, crank_angle_deg=r.series['crank_angle_deg'])
              for oil, r in plain.items()}
    wave = float(cases[0].flat['contact.wave_height_m'])
    return claim_checks.all_claims({o: r.summary for o, r in plain.items()}, series, fields,
                                   {o: len(r.cycles) for o, r in plain.items()},
                                   {o: bool(r.converged) for o, r in plain.items()}, wave)


def write_paper(out, cases, results, cf_key):
    """Write table3.*, claims.*, the C_f and cavitation figures; print table and claims."""
    plain, other = _split(cases, results)
    rows = side_by_side({oil: r.summary for oil, r in plain.items()})
    found = paper_claims(cases, results)
    claim_rows = [vars(c) for c in found]
    files = [out / 'table3.csv', out / 'claims.csv', out / 'paper.md']
    tables.write_csv(files[0], TABLE3_COLUMNS, rows)
    tables.write_csv(files[1], CLAIM_COLUMNS, claim_rows)
    claims_md = ['| claim | paper | ours | holds |', '|---|---|---|---|'] + [
        f'| {c.name} | {c.paper} | {c.ours} | {"yes" if c.holds else "**no**"} |'
        for c in found]
    text = markdown_table(rows) + '\n\n' + '\n'.join(claims_md) + '\n'
    files[2].write_text(text)
    print(text)
    title = case_title(cases[0].flat, list(plain))
    # The C_f effect: friction force and power loss of one oil at each C_f.
    cf_runs = [(c, r) for c, r in other if 'cf' in c.tags]
    if cf_runs:
        oil = cf_runs[0][0].tags['oil']
        cf_cases = sorted([(float(cases[0].flat[cf_key]), plain[oil])]
                          + [(c.tags['cf'], r) for c, r in cf_runs],
                          key=lambda pair: pair[0])
        curves = [(f'C_f = {cf:g}', r.series) for cf, r in cf_cases]
        cf_title = case_title(dict(cases[0].flat, **{'oil.name': oil}), with_cf=False)
        files += plots.save(plots.crank_angle_figure(('friction_force_n', 'power_loss_w'),
                                                     curves, title='last cycle: ' + cf_title),
                            out / 'cf_friction_force.png')
    # Fig. 14: the oil content of SAE-20 against SAE-30 at the cavitation angles.
    for angle in claim_checks.CAVITATION_ANGLES_DEG:
        entries = []
        for oil in ('SAE-20', 'SAE-30'):
            if oil in plain:
                fields = dict(plain[oil].fields,
                              crank_angle_deg=plain[oil].series['crank_angle_deg'])
                entries.append((oil, fields, plots.nearest_step(fields['crank_angle_deg'],
                                                                angle)))
        if entries:
            files += plots.save(plots.snapshot_figure(angle, entries, title),
                                out / f'fill_sae20_sae30_{angle:g}deg.png')
    # The cylinder pressure that drives the case (not published by the paper).
    first = next(iter(plain.values()))
    curves = [('cylinder pressure', {'crank_angle_deg': first.series['crank_angle_deg'],
                                     'cylinder_pressure_pa':
                                         np.asarray(first.series['cylinder_pressure_pa'])})]
    files += plots.save(plots.crank_angle_figure(('cylinder_pressure_pa',), curves,
                                                 title='input: ' + title),
                        out / 'cylinder_pressure.png')
    return files
