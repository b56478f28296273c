"""/diagnostics levels: the worst problem sets the level and every problem is named."""

import math

from diagnostic_msgs.msg import DiagnosticStatus

from skirt_ros import node_diagnostics as nd

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def solver_stats(**changes):
    stats = {k: 0 for k in (
        'steps_solved', 'steps_queued', 'steps_waiting_for_pressure', 'steps_dropped',
        'cycles_skipped', 'steps_skipped', 'resyncs', 'not_converged', 'runaway',
        'films_withheld', 'solver_errors', 'solver_errors_in_period', 'runaway_in_period',
        'gaps_resumed', 'steps_pressure_stale', 'solver_restarts',
        'not_converged_in_period', 'steps_dropped_in_period')}
    stats.update({'lag_s': 0.0, 'last_solver_time_s': 0.0, 'last_error': '',
                  'last_failure': '', 'steps_solved': 10})
    stats.update(changes)
    return stats


def test_falling_behind_alone_is_a_warning():
    status = nd.solver_status(solver_stats(steps_dropped_in_period=30))
    assert status.level == WARN and status.message == 'falling behind: 30 steps dropped'


def test_falling_behind_names_the_skipped_cycles_and_both_paces():
    status = nd.solver_status(solver_stats(
        steps_dropped_in_period=150, cycles_skipped_in_period=1, input_ms_per_step=0.8333,
        solver_ms_per_step=1.1049))
    assert status.level == WARN
    assert status.message == ('falling behind: 150 steps dropped, 1 cycle skipped: a step '
                              'arrives every 0.83 ms, the solver takes 1.10 ms')
    values = {kv.key: kv.value for kv in status.values}
    assert (values['input_ms_per_step'], values['solver_ms_per_step']) == ('0.8333', '1.1049')
    # A period that did not measure a pace leaves both out of the text.
    status = nd.solver_status(solver_stats(steps_dropped_in_period=150,
                                           cycles_skipped_in_period=2,
                                           input_ms_per_step=math.nan))
    assert status.message == 'falling behind: 150 steps dropped, 2 cycles skipped'


def test_falling_behind_does_not_hide_non_convergence():
    status = nd.solver_status(solver_stats(
        steps_dropped_in_period=30, not_converged_in_period=4,
        last_failure='step at 365 deg of cycle 2: Newton did not converge'))
    assert status.level == ERROR
    assert status.message == ('4 steps not converged; last: step at 365 deg of cycle 2: '
                              'Newton did not converge; falling behind: 30 steps dropped')


def test_runaway_and_solver_errors_are_errors_listed_first():
    status = nd.solver_status(solver_stats(
        solver_errors_in_period=1, last_error='step at 5 deg: ZeroDivisionError: x',
        runaway_in_period=2, last_failure='runaway: eccentricity 1e+53 m'))
    assert status.level == ERROR
    assert status.message.startswith('solver raised: step at 5 deg: ZeroDivisionError: x; '
                                     '2 steps ran away')


def test_no_problem_is_ok():
    assert nd.solver_status(solver_stats()).level == OK


def warmup(residuals, max_cycles=12):
    return nd.warmup_status({'periodic_residuals': residuals, 'periodic_tolerance': 1e-3,
                             'cycles_completed': len(residuals), 'max_cycles': max_cycles})


def test_warmup_ok_while_converging_within_max_cycles():
    status = warmup([math.nan, 0.2, 0.02])
    assert status.level == OK and status.message == 'warming up: about 2 cycles until periodic'
    assert warmup([math.nan, 0.2, 2e-4]).message == 'periodic'
    assert warmup([math.nan]).level == OK


def test_warmup_warns_when_the_estimate_is_absurd_or_not_decaying():
    # the case: a residual that hardly decays gives ~1e16 cycles: never "OK"
    slow = warmup([0.5, 0.5 * (1 - 1e-15)])
    assert slow.level == WARN and 'more than solver.max_cycles = 12' in slow.message
    growing = warmup([0.1, 0.2])
    assert growing.level == WARN and growing.message.startswith('not approaching periodic')


def test_identity_warns_on_namesakes():
    assert nd.identity_status({'namesakes': 0, 'node_name': '/skirt_solver'}).level == OK
    status = nd.identity_status({'namesakes': 1, 'node_name': '/skirt_solver'})
    assert status.level == WARN and '1 other node(s) named /skirt_solver' in status.message


def test_logging_is_an_error_when_the_log_stopped_and_a_warning_when_it_lost_messages():
    stopped = {'mcap_ok': False, 'mcap_error': 'MCAP log x.mcap: write failed: No space left '
               'on device', 'mcap_messages_dropped': 40}
    status = nd.logging_status({'logging': stopped})
    assert status.level == ERROR and status.message == stopped['mcap_error']
    status = nd.logging_status({'logging': {'mcap_ok': True, 'mcap_error': '',
                                            'mcap_messages_dropped': 3}})
    assert status.level == WARN
    assert status.message == "3 messages not in the MCAP log (its writer's queue was full)"
    status = nd.logging_status({'logging': {'mcap_ok': True, 'mcap_error': '',
                                            'mcap_messages_dropped': 0}})
    assert (status.level, status.message) == (OK, 'ok')
    assert (nd.logging_status({'logging': {}}).message) == 'off'
