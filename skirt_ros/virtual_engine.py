"""
Node virtual_engine: publishes crank angle and cylinder pressure like a test bench.

Samples every `resolution_deg` at `engine.speed_rpm`, paced in real time times
`rate_factor`; the stamps are engine time (start time + k * sample period), so a
receiver derives the configured speed from them whatever the rate factor.
Pressure comes from the core single-zone model, or from a CSV trace
(`pressure_trace_path`); `cycle_variation` scales the heat release of each cycle by
1 + cycle_variation * N(0, 1) (seeded). With `cycles` > 0 it publishes that many
cycles plus the closing sample and exits. With `block_samples` > 0 it publishes
the same samples as skirt_msgs/CrankPressureBlock messages of that many samples
on /engine/crank_pressure_block instead of the two per-sample topics, ticking
once a block.
The per-sample messages are written straight as CDR bytes (io/cdr.py): building
and converting two messages per sample cost about 14 us each.
With `wait_for_node` it starts only once skirt_solver's /skirt/status says its
input readers hear every publisher of the engine's input topics (node_status.py):
a writer that sees a reader does not mean the reader sees it.
"""

import array

from dataclasses import replace
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock

from skirt_ros import node_status
from skirt_ros import stop_signals
from skirt_ros import topics
from skirt_ros.core.config import ConfigError, EngineConfig, Parameter, PressureModelConfig
from skirt_ros.core.pressure_model import CylinderPressureModel, PressureTrace
from skirt_ros.core.pressure_model import trace_unit_warnings
from skirt_ros.io.cdr import crank_angle_writer, fluid_pressure_writer
from skirt_ros.io.messages import time_from_ns
from skirt_ros.node_params import command_line_overrides, declare, init_ros, table_for
from skirt_ros.node_params import unknown_parameter_warnings


ENGINE_NODE_PARAMETERS = (
    Parameter('resolution_deg', 1.0, float, 0.0, 90.0, unit='deg',
              description='crank angle between two samples'),
    Parameter('rate_factor', 1.0, float, 0.0, 1000.0,
              description='engine time per wall time (1 = real time)'),
    Parameter('cycles', 0, int, 0, 10**9, low_inclusive=True,
              description='cycles to publish before exiting (0 = run until stopped)'),
    Parameter('start_angle_deg', 0.0, float, 0.0, 720.0, unit='deg', low_inclusive=True,
              high_inclusive=False, description='crank angle of the first sample'),
    Parameter('pressure_trace_path', '', str,
              description='CSV trace (crank angle deg, pressure Pa); empty = pressure model'),
    Parameter('cycle_variation', 0.0, float, 0.0, 1.0, low_inclusive=True,
              description='relative standard deviation of the heat release per cycle'),
    Parameter('seed', 0, int, 0, 2**31 - 1, low_inclusive=True,
              description='seed of the cycle-to-cycle variation'),
    Parameter('wait_for_subscribers', 0, int, 0, 1000, low_inclusive=True,
              description='start once both topics have this many subscribers'),
    Parameter('wait_for_node', False, bool,
              description='start once skirt_solver reports (on /skirt/status) that it is '
                          'ready and its readers have matched every publisher of both topics'),
    Parameter('reliable', False, bool,
              description='publish reliable instead of best effort'),
    Parameter('publish_period_s', 0.001, float, 0.0, 1.0, unit='s',
              description='pacing timer period; each tick publishes the samples due '
                          '(with block_samples, at least the wall time of one block)'),
    Parameter('block_samples', 0, int, 0, 100000, low_inclusive=True,
              description='publish CrankPressureBlock messages of this many samples on '
                          'engine/crank_pressure_block instead of the per-sample topics '
                          '(0 = per-sample topics)'),
)


class EngineSchedule:
    """Sample k of the virtual engine: stamp offset, angle, cycle and pressure (no ROS)."""

    def __init__(self, speed_rpm, resolution_deg, start_angle_deg=0.0, cycles=0,
                 pressure_for_cycle=None):
        """Set up; pressure_for_cycle(cycle) returns an object with pressure_pa(angle)."""
        if not speed_rpm > 0:
            raise ConfigError(f'engine.speed_rpm = {speed_rpm!r}: must be > 0 rpm for the '
                              'virtual engine')
        self.speed_rpm = speed_rpm
        self.resolution_deg = resolution_deg
        self.start_angle_deg = start_angle_deg
        self.sample_period_s = resolution_deg / (6.0 * speed_rpm)
        self.n_samples = (int(round(cycles * 720.0 / resolution_deg)) + 1) if cycles else None
        self._pressure_for_cycle = pressure_for_cycle
        self._cycle = None
        self._k0 = 0
        self._pressures = None

    def sample(self, k):
        """Return (offset_ns, angle_deg, cycle, pressure_pa) of sample k."""
        travelled = self.start_angle_deg + k * self.resolution_deg
        cycle = int(travelled // 720.0)
        if cycle != self._cycle:
            self._cycle = cycle
            self._cache_cycle(cycle)
        angle = travelled - 720.0 * cycle
        offset_ns = round(k * self.sample_period_s * 1e9)
        return offset_ns, angle, cycle, float(self._pressures[k - self._k0])

    def _cache_cycle(self, cycle):
        """Evaluate the pressure of every sample of this cycle in one vectorized call."""
        res, start = self.resolution_deg, self.start_angle_deg
        self._k0 = max(0, math.ceil((720.0 * cycle - start) / res - 1e-9))
        k1 = math.ceil((720.0 * (cycle + 1) - start) / res - 1e-9)
        travelled = start + np.arange(self._k0, k1 + 1) * res
        source = self._pressure_for_cycle(cycle)
        self._pressures = np.atleast_1d(source.pressure_pa(travelled - 720.0 * cycle))


def pressure_source(engine_cfg, model_cfg, trace_path='', variation=0.0, seed=0, warn=None):
    """
    Return pressure_for_cycle(cycle): the model (varied per cycle) or the CSV trace.

    warn(text) is told of a trace's implausible units (bar, rad).
    """
    if trace_path:
        if variation > 0:
            raise ConfigError('cycle_variation needs the pressure model; it is not applied '
                              'to a pressure_trace_path')
        try:
            trace = PressureTrace.from_csv(trace_path)
        except OSError as err:
            raise ConfigError(f'pressure_trace_path = {trace_path!r}: {err.strerror}') from None
        except ValueError as err:
            raise ConfigError(f'pressure_trace_path: {err}') from None
        for text in trace_unit_warnings(trace) if warn is not None else ():
            warn(f'pressure_trace_path: {text}')
        return lambda cycle: trace
    if variation == 0:
        model = CylinderPressureModel(engine_cfg, model_cfg)
        return lambda cycle: model
    rng = np.random.default_rng(seed)

    def varied(cycle):
        scale = max(0.0, 1.0 + variation * float(rng.standard_normal()))
        cfg = replace(model_cfg, heat_release_j=model_cfg.heat_release_j * scale)
        return CylinderPressureModel(engine_cfg, cfg)
    return varied


class VirtualEngine(Node):
    """Publishes CrankAngle and FluidPressure samples paced by a timer."""

    def __init__(self, argv=None, context=None):
        """Declare the parameters and set up publishers and the pacing timer."""
        table = table_for(('engine.', 'pressure_model.'))
        super().__init__('virtual_engine', context=context,
                         parameter_overrides=command_line_overrides(
                             argv, table + ENGINE_NODE_PARAMETERS))
        values = declare(self, table)
        values.update(declare(self, ENGINE_NODE_PARAMETERS))
        for text in unknown_parameter_warnings(self):
            self.get_logger().warning(text)
        self.values = values
        engine_cfg = EngineConfig.from_flat(values)
        model_cfg = PressureModelConfig.from_flat(values)
        self.schedule = EngineSchedule(
            engine_cfg.speed_rpm, values['resolution_deg'], values['start_angle_deg'],
            values['cycles'], pressure_source(engine_cfg, model_cfg,
                                              values['pressure_trace_path'],
                                              values['cycle_variation'], values['seed'],
                                              warn=self.get_logger().warning))
        reliability = (ReliabilityPolicy.RELIABLE if values['reliable']
                       else ReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=reliability)
        self.block_samples = values['block_samples']
        if self.block_samples:
            self.block_pub = self.create_publisher(CrankPressureBlock,
                                                   topics.CRANK_PRESSURE_BLOCK, qos)
            self._input_publishers = (self.block_pub,)
        else:
            self.crank_pub = self.create_publisher(CrankAngle, topics.CRANK_ANGLE, qos)
            self.pressure_pub = self.create_publisher(FluidPressure, topics.CYLINDER_PRESSURE, qos)
            self._input_publishers = (self.crank_pub, self.pressure_pub)
        self._crank_cdr = crank_angle_writer('crankshaft')
        self._pressure_cdr = fluid_pressure_writer('cylinder')
        self.node_status = None
        if values['wait_for_node']:
            self.create_subscription(DiagnosticStatus, topics.STATUS,
                                     self._on_node_status, node_status.STATUS_QOS)
        self.rate_factor = values['rate_factor']
        self.published = 0
        self.done = False
        self.wall_s = 0.0
        self._t0_wall = None
        self._t0_ns = None
        self._timer = self.create_timer(values['publish_period_s'], self._tick)

    def _on_node_status(self, msg):
        self.node_status = msg

    def _ready(self):
        """Tell whether the subscribers (and with wait_for_node, the node) hear us."""
        want = self.values['wait_for_subscribers']
        if not all(pub.get_subscription_count() >= want for pub in self._input_publishers):
            return False
        if not self.values['wait_for_node']:
            return True
        counts = {pub.topic_name: self.count_publishers(pub.topic_name)
                  for pub in self._input_publishers}
        return node_status.inputs_matched(self.node_status, counts)

    def _tick(self):
        """Publish every sample due by now."""
        if self.done:
            return
        if self._t0_wall is None:
            if not self._ready():
                return
            self._t0_wall = time.monotonic()
            self._t0_ns = self.get_clock().now().nanoseconds
            self._pace_blocks()
            self.get_logger().info(
                f'publishing at {self.schedule.speed_rpm:g} rpm, every '
                f'{self.schedule.resolution_deg:g} deg, rate factor {self.rate_factor:g}')
        engine_s = (time.monotonic() - self._t0_wall) * self.rate_factor
        due = math.floor(engine_s / self.schedule.sample_period_s) + 1
        if self.schedule.n_samples is not None:
            due = min(due, self.schedule.n_samples)
        if self.block_samples:
            self._publish_blocks(due)
        else:
            while self.published < due:
                self._publish(self.published)
                self.published += 1
        if self.schedule.n_samples is not None and self.published >= self.schedule.n_samples:
            self.done = True
            self.wall_s = time.monotonic() - self._t0_wall

    def _pace_blocks(self):
        """With blocks, tick once a block from the start: a 1 ms tick cost 40 % of a core."""
        block_wall_s = self.block_samples * self.schedule.sample_period_s / self.rate_factor
        if block_wall_s <= self.values['publish_period_s']:
            return
        # Started now, the timer ticks just after each block is due (its phase is the start).
        self.destroy_timer(self._timer)
        self._timer = self.create_timer(block_wall_s, self._tick)

    def log_published(self, how):
        """Log the samples published and their rate, ending with how ('exiting', 'stopped')."""
        if self._t0_wall is None:
            return      # never started publishing
        wall_s = self.wall_s if self.done else time.monotonic() - self._t0_wall
        self.get_logger().info(f'published {self.published} samples in {wall_s:.3f} s '
                               f'({self.published / max(wall_s, 1e-9):.0f} per s per topic); '
                               f'{how}')

    def _publish(self, k):
        offset_ns, angle, cycle, pressure = self.schedule.sample(k)
        stamp_ns = self._t0_ns + offset_ns
        self.pressure_pub.publish(self._pressure_cdr.pack(stamp_ns, pressure, 0.0))
        self.crank_pub.publish(self._crank_cdr.pack(stamp_ns, angle, self.schedule.speed_rpm,
                                                    cycle))

    def _publish_blocks(self, due):
        """Publish the complete blocks due (and the last, shorter one at the end)."""
        size = self.block_samples
        last = self.schedule.n_samples is not None and due == self.schedule.n_samples
        while due - self.published >= size or (last and self.published < due):
            n = min(size, due - self.published)
            offsets, angles, _, pressures = zip(*(
                self.schedule.sample(k) for k in range(self.published, self.published + n)))
            stamps = array.array('q', [self._t0_ns + offset for offset in offsets])
            msg = CrankPressureBlock(speed_rpm=self.schedule.speed_rpm, stamp_ns=stamps,
                                     crank_angle_deg=array.array('d', angles),
                                     cylinder_pressure_pa=array.array('d', pressures))
            msg.header.stamp = time_from_ns(stamps[-1])
            msg.header.frame_id = 'crankshaft'
            self.block_pub.publish(msg)
            self.published += n


def main(args=None):
    """Run the virtual engine until stopped or until its cycles are published."""
    argv = sys.argv if args is None else args
    if init_ros(args, argv, 'virtual_engine', 'virtual_engine'):
        return 2
    node = None
    rc = 0
    try:
        node = VirtualEngine(argv)
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        if node.done:
            node.log_published('exiting')
            time.sleep(0.5)  # let best-effort samples in flight reach the subscribers
    except ConfigError as err:
        print(f'virtual_engine: {err}', file=sys.stderr, flush=True)
        rc = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None:    # the same line: a soak stopped by hand still has its count
            node.log_published('stopped')
    finally:
        # Stopping already: a second SIGINT (e.g. from a parent's stop) must not interrupt
        # the teardown with a KeyboardInterrupt traceback, nor the closing of the log.
        stop_signals.ignore()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
