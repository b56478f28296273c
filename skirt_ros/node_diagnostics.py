"""
/diagnostics of the skirt_solver node: one DiagnosticStatus per task.

Tasks: ``skirt_solver: inputs`` (rates, rejected inputs by reason), ``skirt_solver:
solver`` (lag, dropped and skipped steps, convergence), ``skirt_solver: warm-up``
(cycles until periodic), ``skirt_solver: logging`` (MCAP and Rerun sinks) and
``skirt_solver: identity`` (other nodes of the same name on the domain).
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

NODE_NAME = 'skirt_solver'
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def cycles_until_periodic(residuals, tolerance):
    """
    Estimate the cycles still needed before the periodic residual falls below tolerance.

    0 when the last residual is below it; None when unknown (too few cycles, not decaying).
    Assumes geometric decay, r_n = r_0 q^n, fitted to the last two residuals.
    """
    finite = [r for r in residuals if r is not None and math.isfinite(r)]
    if finite and finite[-1] <= tolerance:
        return 0
    if len(finite) < 2 or not 0 < finite[-1] < finite[-2]:
        return None
    q = finite[-1] / finite[-2]
    return max(1, math.ceil(math.log(tolerance / finite[-1]) / math.log(q)))


def _status(task, level, message, values):
    return DiagnosticStatus(
        level=level, name=f'{NODE_NAME}: {task}', message=message, hardware_id=NODE_NAME,
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])


def _text(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def inputs_status(stats):
    """Report input rates and rejected inputs; WARN while inputs are rejected or missing."""
    rejected = stats['rejected']
    new_rejected = stats['rejected_in_period']
    values = {'crank_angle_rate_hz': stats['crank_rate_hz'],
              'cylinder_pressure_rate_hz': stats['pressure_rate_hz'],
              'crank_angle_received': stats['received'].get('crank', 0),
              'cylinder_pressure_received': stats['received'].get('pressure', 0)}
    values.update({f'rejected.{reason}': rejected.get(reason, 0) for reason in stats['reasons']})
    if stats['crank_rate_hz'] == 0:
        return _status('inputs', WARN, 'no crank angle received', values)
    if new_rejected:
        worst = max(new_rejected, key=new_rejected.get)
        return _status('inputs', WARN, f'{sum(new_rejected.values())} inputs rejected '
                       f'(most: {worst})', values)
    return _status('inputs', OK, 'receiving', values)


def solver_status(stats):
    """
    Report steps made, lag, dropped/skipped steps and convergence, worst problem first.

    Every problem of the period is named in the message; the level is the worst one's:
    a solver exception, a step that did not converge or ran away (ERROR) outrank falling
    behind (WARN), so a WARN never hides an ERROR.
    """
    values = {k: stats[k] for k in (
        'steps_solved', 'steps_queued', 'steps_waiting_for_pressure', 'steps_dropped',
        'cycles_skipped', 'steps_skipped', 'resyncs', 'lag_s', 'last_solver_time_s',
        'not_converged', 'runaway', 'films_withheld', 'solver_errors', 'gaps_resumed',
        'steps_pressure_stale', 'solver_restarts')}
    for key in ('input_ms_per_step', 'solver_ms_per_step'):   # of the period; nan: unknown
        values[key] = stats.get(key, math.nan)
    values['last_failure'] = stats['last_failure']
    problems = []   # (level, text), in order of importance
    if stats['solver_errors_in_period']:
        problems.append((ERROR, f'solver raised: {stats["last_error"]}'))
    if stats['runaway_in_period']:
        problems.append((ERROR, f'{stats["runaway_in_period"]} steps ran away'))
    if stats['not_converged_in_period']:
        problems.append((ERROR, f'{stats["not_converged_in_period"]} steps not converged'))
    if stats['runaway_in_period'] or stats['not_converged_in_period']:
        problems.append((ERROR, f'last: {stats["last_failure"]}'))
    if stats['steps_dropped_in_period']:
        problems.append((WARN, behind_text(stats)))
    if not problems:
        return _status('solver', OK, 'stepping' if stats['steps_solved'] else 'waiting',
                       values)
    level = max(level for level, _ in problems)
    return _status('solver', level, '; '.join(text for _, text in problems), values)


def behind_text(stats):
    """Say how far the solver is behind: the period's dropped steps, skipped cycles, paces."""
    text = f'falling behind: {stats["steps_dropped_in_period"]} steps dropped'
    skipped = stats.get('cycles_skipped_in_period', 0)
    if skipped:
        text += f', {counted(skipped, "cycle")} skipped'
    return text + paces_text(stats)


def counted(n, noun):
    """Return '1 cycle', '2 cycles': n and the noun, plural unless n is 1."""
    return f'{n} {noun}' + ('' if n == 1 else 's')


def paces_text(stats):
    """
    Return ': a step arrives every X ms, the solver takes Y ms' of the period, or ''.

    The two paces tell the bench engineer by how much each step is too slow; left out
    where the period did not measure them (nan).
    """
    pace_in = stats.get('input_ms_per_step', math.nan)
    pace_solver = stats.get('solver_ms_per_step', math.nan)
    if not (math.isfinite(pace_in) and math.isfinite(pace_solver)):
        return ''
    return f': a step arrives every {pace_in:.2f} ms, the solver takes {pace_solver:.2f} ms'


def warmup_status(stats):
    """
    Report cycles done, periodic residual and the estimated cycles until periodic.

    OK while the residual decays towards the tolerance within solver.max_cycles more
    cycles; WARN when it does not decay, or would need more than that.
    """
    remaining = cycles_until_periodic(stats['periodic_residuals'], stats['periodic_tolerance'])
    residuals = [r for r in stats['periodic_residuals'] if r is not None and math.isfinite(r)]
    max_cycles = stats.get('max_cycles', 12)
    values = {'cycles_completed': stats['cycles_completed'],
              'periodic_residual': residuals[-1] if residuals else math.nan,
              'periodic_tolerance': stats['periodic_tolerance'],
              'cycles_until_periodic': 'unknown' if remaining is None else remaining}
    if remaining == 0:
        return _status('warm-up', OK, 'periodic', values)
    if len(residuals) < 2:
        return _status('warm-up', OK, f'warming up: {stats["cycles_completed"]} cycles done, '
                       'too few to estimate the cycles until periodic', values)
    if remaining is None:
        return _status('warm-up', WARN, f'not approaching periodic: residual '
                       f'{residuals[-1]:.3g} after {residuals[-2]:.3g} (tolerance '
                       f'{stats["periodic_tolerance"]:.3g})', values)
    if remaining > max_cycles:
        return _status('warm-up', WARN, f'barely approaching periodic: about {remaining:.3g} '
                       f'cycles until periodic (more than solver.max_cycles = {max_cycles})',
                       values)
    return _status('warm-up', OK, f'warming up: about {remaining} cycles until periodic',
                   values)


def identity_status(stats):
    """Report the node's name; WARN while other nodes of the same name are on the domain."""
    values = {'node_name': stats.get('node_name', NODE_NAME),
              'other_nodes_of_this_name': stats.get('namesakes', 0)}
    if values['other_nodes_of_this_name']:
        return _status('identity', WARN, f'{values["other_nodes_of_this_name"]} other node(s) '
                       f'named {values["node_name"]} on this domain', values)
    return _status('identity', OK, 'unique name', values)


def logging_status(stats):
    """Report the state of the MCAP and Rerun sinks."""
    values = dict(stats['logging'])
    errors = [v for k, v in values.items() if k.endswith('error') and v]
    if errors:
        return _status('logging', ERROR, '; '.join(errors), values)
    if values.get('mcap_messages_dropped'):
        return _status('logging', WARN, f'{values["mcap_messages_dropped"]} messages not in the '
                       "MCAP log (its writer's queue was full)", values)
    return _status('logging', OK, 'ok' if values else 'off', values)


def diagnostic_array(stats, stamp):
    """Build the DiagnosticArray of one stats snapshot."""
    msg = DiagnosticArray(status=[inputs_status(stats), solver_status(stats),
                                  warmup_status(stats), logging_status(stats),
                                  identity_status(stats)])
    msg.header.stamp = stamp
    return msg
