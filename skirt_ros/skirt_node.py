"""
Node skirt_solver: the piston-skirt solver stepped live by crank angle and pressure.

Subscribes engine/crank_angle (skirt_msgs/CrankAngle), engine/cylinder_pressure
(sensor_msgs/FluidPressure) and engine/crank_pressure_block (skirt_msgs/CrankPressureBlock,
the same samples in blocks) best effort. Callbacks only validate and queue (stepping.py
holds the bad-input policy); a worker thread (solver_worker.py) has the solver step
each request, in its own process by default (solver_process.py: the input callbacks
and the solver then do not share one interpreter lock), and hands each step to a list
of sinks (core/sinks.py): the publishers of
skirt/state, skirt/film, skirt/film_image/<field> and skirt/cycle (io/ros_sink.py),
the MCAP log (io/mcap_sink.py) and Rerun (io/rerun_sink.py). The node itself
publishes /diagnostics and skirt/status (the startup handshake, node_status.py).
Names are relative (skirt_ros/topics.py): a namespace moves them all.
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock

from skirt_ros import dds_profile
from skirt_ros import node_diagnostics
from skirt_ros import node_sinks
from skirt_ros import node_status
from skirt_ros import stop_signals
from skirt_ros import topics
from skirt_ros.core.compile_kernels import kernels_cached
from skirt_ros.core.compile_kernels import load_kernels
from skirt_ros.core.config import ConfigError, oil_name_parameter, PARAMETERS
from skirt_ros.core.config import resolve_oil, SimConfig, validated_values
from skirt_ros.cpu_affinity import check_solver_cpu, pin_process
from skirt_ros.io import messages
from skirt_ros.io.cdr import read_crank_angle, read_fluid_pressure
from skirt_ros.io.config_file import default_config_dir
from skirt_ros.io.config_file import load_oils
from skirt_ros.node_params import command_line_overrides, declare, init_ros
from skirt_ros.node_params import SOLVER_NODE_PARAMETERS
from skirt_ros.node_params import unknown_parameter_warnings
from skirt_ros.qos import DIAGNOSTICS_QOS
from skirt_ros.solver_process import build_simulation, InlineSolver, ProcessSolver
from skirt_ros.solver_process import SolverProcessError
from skirt_ros.solver_worker import SolverWorker
from skirt_ros.stepping import CrankStepper, POLICY, REJECT_REASONS, StepperConfig, StepQueue

# One callback takes at most this many queued samples, so the other topic is served too.
DRAIN_MAX = 256
RUNTIME_KEYS = ('oil.', 'contact.boundary_friction_coefficient', 'film_every_n_steps')
# The film_every_n_steps the falling-behind warning suggests: 9 in 10 elastic steps at
# 1000 rpm against 3 in 4 with every film (README, "Real time with the elastic skirt").
FEWER_FILMS = 10


class SkirtSolverNode(Node):
    """Thin ROS layer over Simulation: inputs -> CrankStepper -> worker -> sinks."""

    def __init__(self, argv=None):
        """Declare parameters, build the solver, sinks, publishers and subscriptions."""
        table = PARAMETERS + SOLVER_NODE_PARAMETERS
        super().__init__('skirt_solver',
                         parameter_overrides=command_line_overrides(argv, table))
        self.oils = load_oils()
        oil_choices = oil_name_parameter(self.oils).choices
        values = declare(self, PARAMETERS, choices={'oil.name': oil_choices})
        self.settings = declare(self, SOLVER_NODE_PARAMETERS)
        for text in unknown_parameter_warnings(self):
            self.get_logger().warning(text)
        self.config = SimConfig.from_flat(values, self.oils)
        s = self.settings
        try:
            stepper_cfg = StepperConfig(
                step_deg=self.config.solver.step_deg, max_angle_jump_deg=s['max_angle_jump_deg'],
                min_speed_rpm=s['min_speed_rpm'], max_speed_rpm=s['max_speed_rpm'],
                pressure_timeout_s=s['pressure_timeout_s'], max_pressure_pa=s['max_pressure_pa'])
            node_cpus = check_solver_cpu(s['solver_cpu'], s['solver_process'])
        except ValueError as err:
            raise ConfigError(str(err)) from None
        self.stepper = CrankStepper(stepper_cfg)
        self.mcap, self.rerun, self.judge, self.sinks = node_sinks.open_sinks(
            self, s, self.config)
        self.log_inputs = self.mcap is not None and s['mcap_log_inputs']
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                              DIAGNOSTICS_QOS)
        self.status_pub = self.create_publisher(DiagnosticStatus, topics.STATUS,
                                                node_status.STATUS_QOS)
        self._namesakes = 0
        self.queue = StepQueue(s['step_queue_size'], stepper_cfg.steps_per_cycle)
        self.worker = SolverWorker(self._start_solver(s['solver_process'], s['solver_cpu']),
                                   self.queue, self.sinks, self._on_solver_error)
        if node_cpus is not None:   # after the solver process started: it is not the node's
            pin_process(set(node_cpus))
            self.get_logger().info(f'solver process on CPU {s["solver_cpu"]}, the node on '
                                   f'{", ".join(map(str, node_cpus))}')
        input_qos = QoSProfile(depth=s['input_queue_size'], history=HistoryPolicy.KEEP_LAST,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        self.crank_sub = self.create_subscription(
            CrankAngle, topics.CRANK_ANGLE, self._on_crank, input_qos, raw=True,
            event_callbacks=self._matched_events())
        self.pressure_sub = self.create_subscription(
            FluidPressure, topics.CYLINDER_PRESSURE, self._on_pressure, input_qos, raw=True,
            event_callbacks=self._matched_events())
        self.block_sub = self.create_subscription(
            CrankPressureBlock, topics.CRANK_PRESSURE_BLOCK, self._on_block, input_qos,
            raw=True, event_callbacks=self._matched_events())
        self._rejected_seen = {}
        self._rejected_total_seen = 0
        self._last_warn = {}
        self._diag = {'t': time.monotonic(), 'received': {}, 'rejected': {},
                      'dropped': 0, 'errors': 0, 'not_converged': 0, 'solved': 0,
                      'solver_time_s': 0.0, 'cycles_skipped': 0}
        self._behind_warned_at = -1e9
        self._mcap_error_logged = False
        self._mcap_dropped_warned = 0
        self._mcap_pieces_said = 0
        self.create_timer(s['diagnostics_period_s'], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.worker.start()
        # After every start-up check: a refused start prints its one line and nothing else.
        self.get_logger().info(f'package configuration: {default_config_dir()}')
        self.get_logger().info(f'Fast DDS profile: {dds_profile.profile_in_use()}')
        self.get_logger().info(
            f'stepping every {self.config.solver.step_deg:g} deg on a '
            f'{self.config.grid.n_axial}x{self.config.grid.n_circumferential} grid per land, '
            f'oil {self.config.oil.name}, {self.worker.solver.skirt_description}')
        # What the model's build logged (a failed or poor load basis), once and in
        # rosout, wherever the solver runs.
        for line in self.worker.solver.model_warnings:
            self.get_logger().warning(line)
        self._publish_status(node_status.READY)

    def _start_solver(self, own_process, cpu):
        """Build the solver, kernels loaded (or compiled) now, not on the first step."""
        if not kernels_cached():
            self.get_logger().info('compiling the solver kernels once, about 2 min (numba '
                                   'caches them; a colcon build or make setup does it ahead)')
        if own_process:
            try:
                solver = ProcessSolver(self.config, cpu)
            except SolverProcessError as err:
                self.sinks.close()
                raise ConfigError(str(err)) from None
            self._log_solver_ready(solver.kernel_load_s, solver.model_build_s,
                                   'the solver process')
            return solver
        seconds = load_kernels()
        t0 = time.perf_counter()
        simulation, model_warnings = build_simulation(self.config)
        self._log_solver_ready(seconds, time.perf_counter() - t0, 'the node')
        return InlineSolver(simulation, model_warnings)

    def _log_solver_ready(self, kernel_load_s, model_build_s, where):
        # A design's first start builds its FE compliance and trains its load basis
        # (docs/ELASTIC.md); later starts read both from the cache.
        el = self.config.elastic
        cached = ('' if not el.enabled else
                  ' (compliance and load basis are cached per design)' if el.load_modes > 0
                  else ' (the compliance is cached per design)')
        self.get_logger().info(f'solver kernels ready in {kernel_load_s:.1f} s, model built in '
                               f'{model_build_s:.1f} s{cached}, in {where}')

    # -- startup handshake ---------------------------------------------------------------

    def _matched_events(self):
        return SubscriptionEventCallbacks(
            matched=lambda info: self._publish_status(node_status.READY))

    def _publish_status(self, state):
        """Publish (and log) the status: state and the publishers each input reader matched."""
        matched = {sub.topic_name: sub.get_publisher_count()
                   for sub in (self.crank_sub, self.pressure_sub, self.block_sub)}
        values = {'mcap_path': self.mcap.path if self.mcap is not None else ''}
        msg = node_status.status_msg(state, matched, values)
        try:
            self.status_pub.publish(msg)
        except Exception:  # noqa: B902 rclpy raises RCLError once shut down
            return
        if self.mcap is not None:
            self.mcap.write(self.status_pub.topic_name, msg, time.time_ns())

    def _check_namesakes(self):
        """Warn when another node of this node's name and namespace is on the domain."""
        me = (self.get_name(), self.get_namespace())
        count = sum(1 for n in self.get_node_names_and_namespaces() if n == me)
        if count > 1 and count != self._namesakes:
            self.get_logger().warning(
                f'{count - 1} other node(s) named {self.get_fully_qualified_name()} on ROS '
                f'domain {self.context.get_domain_id()}: their outputs mix with those of this '
                'one, and a set_parameters call reaches whichever answers; give each a '
                'unique name (--ros-args -r __node:=NAME) or domain')
        self._namesakes = count
        return max(0, count - 1)

    def close(self):
        """
        Stop the worker, then close the sinks and finish the MCAP file.

        Returns whether the worker thread ended: if not, it may still publish, and the
        node must not be destroyed under it (rclpy does not guard that).
        """
        if self.context.ok():
            self._publish_status(node_status.STOPPING)
        stopped = self.worker.stop()
        if not stopped:
            self.get_logger().error('the solver worker did not stop within 5 s; the log is '
                                    'closed with what it had')
        self.worker.solver.close()
        self.sinks.close()
        if self.mcap is not None:
            self.mcap.close()
            # The writer may have finished a piece, or failed, since the last diagnostics.
            self._report_logging()
        return stopped

    # -- inputs (executor thread) --------------------------------------------------------

    def _drain(self, sub, data, handle):
        """Handle data, then the samples already queued on sub (fewer executor wake-ups)."""
        handle(data)
        for _ in range(DRAIN_MAX):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            handle(taken[0])

    def _on_crank(self, data):
        self._drain(self.crank_sub, data, self._crank_sample)

    def _on_pressure(self, data):
        self._drain(self.pressure_sub, data, self._pressure_sample)

    def _on_block(self, data):
        self._drain(self.block_sub, data, self._block)

    def _crank_sample(self, data):
        # The stamp and two numbers straight from the CDR bytes (io/cdr.py): about 1 us,
        # where deserialize_message took 15 us per message.
        try:
            stamp_ns, angle_deg, speed_rpm = read_crank_angle(data)
        except Exception:  # noqa: B902 rclpy's deserializer raises several types
            return self._queue_rejected('malformed')
        if self.log_inputs:
            self.mcap.write(self.crank_sub.topic_name, data, time.time_ns(), stamp_ns)
        ready = self.stepper.add_crank(stamp_ns, angle_deg, speed_rpm)
        if ready or self.stepper.rejected_total != self._rejected_total_seen:
            self._queue(ready)

    def _pressure_sample(self, data):
        try:
            stamp_ns, pressure_pa = read_fluid_pressure(data)
        except Exception:  # noqa: B902 rclpy's deserializer raises several types
            return self._queue_rejected('malformed')
        if self.log_inputs:
            self.mcap.write(self.pressure_sub.topic_name, data, time.time_ns(), stamp_ns)
        ready = self.stepper.add_pressure(stamp_ns, pressure_pa)
        if ready or self.stepper.rejected_total != self._rejected_total_seen:
            self._queue(ready)

    def _block(self, data):
        try:
            msg = deserialize_message(data, CrankPressureBlock)
        except Exception:  # noqa: B902 rclpy's deserializer raises several types
            return self._queue_rejected('malformed')
        if self.log_inputs:
            self.mcap.write(self.block_sub.topic_name, data, time.time_ns(),
                            messages.time_to_ns(msg.header.stamp))
        self._queue(self.stepper.add_block(msg.stamp_ns, msg.crank_angle_deg,
                                           msg.cylinder_pressure_pa, msg.speed_rpm))

    def _queue_rejected(self, reason):
        self.stepper.reject(reason)
        self._queue([])

    def _queue(self, ready):
        for request in ready:
            self.queue.put(request)
        if self.stepper.rejected_total != self._rejected_total_seen:
            self._rejected_total_seen = self.stepper.rejected_total
            self._warn_rejections()

    def _warn_rejections(self):
        """One warning per reason per warn_throttle_s, with the count since the last one."""
        now = time.monotonic()
        for reason, count in self.stepper.rejected.items():
            if count == self._rejected_seen.get(reason, 0):
                continue
            if now - self._last_warn.get(reason, -1e9) < self.settings['warn_throttle_s']:
                continue
            new = count - self._last_warn.get(reason + '#', 0)
            self._last_warn[reason], self._last_warn[reason + '#'] = now, count
            self.get_logger().warning(f'{POLICY[reason]} ({reason}: {new} new, {count} total)')
        self._rejected_seen = dict(self.stepper.rejected)

    def _warn_behind(self, stats):
        """Say in the log (not only in /diagnostics) that whole cycles are being skipped."""
        now = time.monotonic()
        if not stats['steps_dropped_in_period'] or \
                now - self._behind_warned_at < self.settings['warn_throttle_s']:
            return
        self._behind_warned_at = now
        cheaper = []     # what makes a step cheaper, of what this node can still change
        if self.sinks.film_every_n_steps < FEWER_FILMS:
            cheaper.append(f'fewer films (film_every_n_steps:={FEWER_FILMS})')
        if self.config.elastic.enabled:
            cheaper.append('the rigid skirt (elastic.enabled:=false)')
        cheaper.append('a coarser grid (docs/SOLVER.md gives its accuracy)')
        self.get_logger().warning(
            f'falling behind{node_diagnostics.paces_text(stats)}: '
            f'{node_diagnostics.counted(stats["steps_dropped"], "step")} dropped, '
            f'{node_diagnostics.counted(stats["cycles_skipped"], "cycle")} skipped so far; '
            f'{", ".join(cheaper)} make each step cheaper')

    def _report_logging(self):
        """
        Say in the log (not only in /diagnostics) that the MCAP log stopped or lost messages.

        A write error (a full disk, a file size limit) stops the log for good: said once.
        Messages dropped without one (the writer's queue full: the disk slower than the
        node's output) are said at most once per warn_throttle_s, when more were dropped.
        Each finished piece of a split log (mcap_split_size_mb) is named once. Called
        with each /diagnostics and once more when the log is closed.
        """
        if self.mcap is None:
            return
        for piece in self.mcap.pieces[self._mcap_pieces_said:]:
            self._mcap_pieces_said += 1
            self.get_logger().info(
                f'MCAP log {self.mcap.path} reached {self.settings["mcap_split_size_mb"]:g} MB '
                f'(mcap_split_size_mb): finished as {piece}; logging goes on in a new file at '
                'the path')
        if self.mcap.error:
            if not self._mcap_error_logged:
                self._mcap_error_logged = True
                self.get_logger().error(
                    f'{self.mcap.error}: {self.mcap.messages_written} messages in it; the node '
                    'goes on solving and publishing')
            return
        dropped = self.mcap.messages_dropped
        if dropped > self._mcap_dropped_warned:
            self._mcap_dropped_warned = dropped
            self.get_logger().warning(
                f"MCAP log {self.mcap.path}: {dropped} messages dropped so far, the writer's "
                'queue full (the disk slower than the outputs); fewer films '
                '(film_every_n_steps) make the log smaller',
                throttle_duration_sec=self.settings['warn_throttle_s'])

    # -- outputs (worker thread): the sinks, core/sinks.py -------------------------------

    def _on_solver_error(self, text):
        self.get_logger().error(f'solver: {text}; step skipped',
                                throttle_duration_sec=self.settings['warn_throttle_s'])

    # -- parameters ----------------------------------------------------------------------

    def _on_set_parameters(self, params):
        """Validate run-time changes; queue them for the worker or refuse with a reason."""
        changes = {}
        for param in params:
            key = param.name
            if not key.startswith(RUNTIME_KEYS):
                return SetParametersResult(successful=False,
                                           reason=f'{key} cannot change at run time')
            value = param.value
            try:
                if key == 'film_every_n_steps':
                    if not (isinstance(value, int) and value >= 1):
                        raise ConfigError(f'{key} = {value!r}: must be an integer >= 1')
                else:
                    value = validated_values({key: value}, prefix=key, oils=self.oils)[key]
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
            changes[key] = value
        try:
            self._apply(changes)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, changes):
        if 'film_every_n_steps' in changes:
            self.sinks.film_every_n_steps = changes['film_every_n_steps']
        oil_keys = [k for k in changes if k.startswith('oil.')]
        if oil_keys:
            values = {p.key: self.get_parameter(p.key).value for p in PARAMETERS
                      if p.key.startswith('oil.')}
            values.update({k: changes[k] for k in oil_keys})
            oil = resolve_oil(values, self.oils)
            self.worker.apply_later('oil', oil)
            self.get_logger().info(f'oil: {values["oil.name"]} from the next step on')
        key = 'contact.boundary_friction_coefficient'
        if key in changes:
            cf = changes[key]
            self.worker.apply_later('boundary_friction_coefficient', cf)
            self.get_logger().info(f'{key}: {cf:g} from the next step on')

    # -- diagnostics ---------------------------------------------------------------------

    def stats(self):
        """Snapshot of the counters /diagnostics reports."""
        now = time.monotonic()
        prev = self._diag
        dt = max(now - prev['t'], 1e-9)
        st, w = self.stepper, self.worker
        received = dict(st.received)
        rejected = dict(st.rejected)
        lag_s = 0.0
        if w.last_stamp_ns and st.last_crank_stamp_ns:
            lag_s = max(0.0, (st.last_crank_stamp_ns - w.last_stamp_ns) * 1e-9)
        stats = {
            'received': received, 'rejected': rejected, 'reasons': REJECT_REASONS,
            'crank_rate_hz': (received.get('crank', 0) - prev['received'].get('crank', 0)) / dt,
            'pressure_rate_hz': (received.get('pressure', 0)
                                 - prev['received'].get('pressure', 0)) / dt,
            'rejected_in_period': {k: v - prev['rejected'].get(k, 0)
                                   for k, v in rejected.items()
                                   if v > prev['rejected'].get(k, 0)},
            'steps_solved': w.steps_solved,
            'steps_queued': len(self.queue) + w.steps_in_flight,   # not yet handed on
            'steps_waiting_for_pressure': st.waiting_steps,
            'steps_dropped': self.queue.steps_dropped, 'steps_skipped': st.steps_skipped,
            'cycles_skipped': self.queue.cycles_skipped,
            'resyncs': st.resyncs, 'lag_s': lag_s, 'last_solver_time_s': w.last_solver_time_s,
            'not_converged': w.not_converged, 'solver_errors': w.errors,
            'last_error': w.last_error, 'gaps_resumed': w.gaps_resumed,
            'steps_pressure_stale': w.steps_pressure_stale,
            'solver_restarts': w.solver.restarts, 'runaway': self.judge.runaway,
            'films_withheld': self.sinks.films_withheld,
            'last_failure': self.judge.last_failure,
            'runaway_in_period': self.judge.runaway - prev.get('runaway', 0),
            'steps_dropped_in_period': self.queue.steps_dropped - prev['dropped'],
            'cycles_skipped_in_period': self.queue.cycles_skipped - prev['cycles_skipped'],
            'input_ms_per_step': 1e3 * self.queue.input_pace_s(),
            'solver_ms_per_step': _solver_pace_ms(w.steps_solved - prev['solved'],
                                                  w.solver_time_s - prev['solver_time_s']),
            'solver_errors_in_period': w.errors - prev['errors'],
            'not_converged_in_period': w.not_converged - prev['not_converged'],
            'cycles_completed': w.cycle_summaries,
            'periodic_residuals': list(w.periodic_residuals),
            'periodic_tolerance': self.config.solver.periodic_tolerance,
            'max_cycles': self.config.solver.max_cycles,
            'logging': self._logging_stats(),
        }
        self._diag = {'t': now, 'received': received, 'rejected': rejected,
                      'dropped': self.queue.steps_dropped, 'errors': w.errors,
                      'not_converged': w.not_converged, 'runaway': self.judge.runaway,
                      'solved': w.steps_solved, 'solver_time_s': w.solver_time_s,
                      'cycles_skipped': self.queue.cycles_skipped}
        return stats

    def _logging_stats(self):
        out = {}
        if self.mcap is not None:
            status = self.mcap.status()
            out.update({f'mcap_{k}': v for k, v in status.items()})
        if self.rerun is not None:
            out['rerun_steps_logged'] = self.rerun.steps_logged
        return out

    def _publish_diagnostics(self):
        """Publish /diagnostics (and log it to the MCAP file, so the log explains itself)."""
        clock = self.get_clock().now()
        stats = self.stats()
        stats['namesakes'] = self._check_namesakes()
        stats['node_name'] = self.get_fully_qualified_name()
        msg = node_diagnostics.diagnostic_array(stats, clock.to_msg())
        self.diag_pub.publish(msg)
        self._warn_behind(stats)
        self._report_logging()
        if self.mcap is not None:
            self.mcap.write(topics.DIAGNOSTICS, msg, time.time_ns(), clock.nanoseconds)


def _solver_pace_ms(solved, solver_time_s):
    """Return the solver's ms per step over steps solved in solver_time_s (nan: none)."""
    return 1e3 * solver_time_s / solved if solved else math.nan


def spin_polling(node, poll_period_s):
    """
    Spin node, resting poll_period_s after each callback: batching on the receive side.

    Samples arriving meanwhile wait in the subscriptions' queues (input_queue_size),
    and the next callback takes them all (_drain). At 12,000 samples a second the
    executor's own Python per wake-up, not the callbacks, was most of the node's input
    cost; resting lets each wake-up serve tens of samples, and frees the interpreter
    lock for the worker thread meanwhile.
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=0.1)
            if poll_period_s > 0.0:
                time.sleep(poll_period_s)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.0)


def main(args=None):
    """Run the skirt_solver node until SIGINT; exit code 2 on a configuration error."""
    argv = sys.argv if args is None else args
    if init_ros(args, argv, 'skirt_solver', 'skirt_node'):
        return 2
    node = None
    rc = 0
    try:
        node = SkirtSolverNode(argv)
        spin_polling(node, node.settings['input_poll_period_s'])
    except ConfigError as err:
        print(f'skirt_node: {err}', file=sys.stderr, flush=True)
        rc = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # Stopping already: a second SIGINT (e.g. from a parent's stop) must not interrupt
        # the teardown with a KeyboardInterrupt traceback, nor the closing of the log.
        stop_signals.ignore()
        if node is not None and node.close():
            node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
