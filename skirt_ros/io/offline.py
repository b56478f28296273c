"""
Offline runs: the solver on recorded engine inputs, without DDS.

`read_engine_inputs` yields the crank-angle and pressure samples of a log, and
its crank-pressure blocks, in receive (log-time) order; `offline_steps` feeds
them through the node's `CrankStepper` into a `Simulation`, exactly as the live
node does; `run_offline`
hands the steps to sinks (core/sinks.py), with an MCAP sink on the live node's
topics when asked. Output log time = log time of the input sample that released
the step (the live node adds its solver lag); publish time = the step's stamp.
"""

from dataclasses import dataclass

from skirt_ros import topics
from skirt_ros.core.sinks import SinkList
from skirt_ros.io import mcap_read
from skirt_ros.stepping import CrankStepper, follows_a_gap

# The live node's topics in the root namespace, as logs record them.
CRANK_TOPIC = topics.absolute(topics.CRANK_ANGLE)
PRESSURE_TOPIC = topics.absolute(topics.CYLINDER_PRESSURE)
BLOCK_TOPIC = topics.absolute(topics.CRANK_PRESSURE_BLOCK)
STATE_TOPIC = topics.absolute(topics.STATE)
FILM_TOPIC = topics.absolute(topics.FILM)
CYCLE_TOPIC = topics.absolute(topics.CYCLE)
# Where an EngineSample of each kind was recorded (and is copied to).
TOPIC_OF_KIND = {'crank': CRANK_TOPIC, 'pressure': PRESSURE_TOPIC, 'block': BLOCK_TOPIC}


@dataclass(frozen=True)
class EngineSample:
    """
    One recorded input: kind 'crank' (angle, speed), 'pressure' or 'block'.

    A block (skirt_msgs/CrankPressureBlock) keeps its arrays in message; its
    stamp_ns is its header's (that of its last sample).
    """

    kind: str
    log_time_ns: int
    stamp_ns: int
    angle_deg: float = 0.0
    speed_rpm: float = 0.0
    pressure_pa: float = 0.0
    message: object = None


def input_topics(path, crank_topic=CRANK_TOPIC, pressure_topic=PRESSURE_TOPIC,
                 block_topic=BLOCK_TOPIC):
    """Return the input topics a log records; McapReadError if it has no inputs."""
    topics = mcap_read.read_topics(path)
    missing = [t for t in (crank_topic, pressure_topic) if t not in topics]
    if missing and block_topic not in topics:
        raise mcap_read.McapReadError(
            f'{path}: no input topics {missing} and no {block_topic} '
            f'(recorded: {sorted(topics)})')
    return [t for t in (crank_topic, pressure_topic, block_topic) if t in topics]


def read_engine_inputs(path, crank_topic=CRANK_TOPIC, pressure_topic=PRESSURE_TOPIC,
                       block_topic=BLOCK_TOPIC):
    """
    Yield the EngineSample of a log's inputs in log-time order, as the live node took them.

    The inputs are the per-sample crank and pressure topics, the block topic, or
    both (the node subscribes to all three). A log with neither the two per-sample
    topics nor the block topic is an McapReadError.
    """
    from skirt_ros.io.messages import time_to_ns
    wanted = input_topics(path, crank_topic, pressure_topic, block_topic)
    for m in mcap_read.read_messages(path, wanted):
        msg = m.decode()
        stamp_ns = time_to_ns(msg.header.stamp)
        if m.topic == crank_topic:
            yield EngineSample('crank', m.log_time_ns, stamp_ns, angle_deg=msg.angle_deg,
                               speed_rpm=msg.speed_rpm, message=msg)
        elif m.topic == pressure_topic:
            yield EngineSample('pressure', m.log_time_ns, stamp_ns,
                               pressure_pa=msg.fluid_pressure, message=msg)
        else:
            yield EngineSample('block', m.log_time_ns, stamp_ns, speed_rpm=msg.speed_rpm,
                               message=msg)


def offline_steps(simulation, samples, stepper=None):
    """
    Drive simulation with samples through a CrankStepper.

    Yield (sample, StepRequest, StepResult, CycleSummary or None) per solver step.
    """
    stepper = stepper or CrankStepper()
    for sample in samples:
        if sample.kind == 'crank':
            ready = stepper.add_crank(sample.stamp_ns, sample.angle_deg, sample.speed_rpm)
        elif sample.kind == 'pressure':
            ready = stepper.add_pressure(sample.stamp_ns, sample.pressure_pa)
        else:
            block = sample.message
            ready = stepper.add_block(block.stamp_ns, block.crank_angle_deg,
                                      block.cylinder_pressure_pa, block.speed_rpm)
        for request in ready:
            # As the live node's worker: never one step across a gap in the input.
            if follows_a_gap(request, simulation.crank_angle_deg,
                             simulation.config.solver.step_deg):
                simulation.resume_after_gap()
            result = simulation.step(request.crank_angle_deg, request.cylinder_pressure_pa,
                                     request.speed_rpm)
            yield sample, request, result, simulation.pop_cycle_summary()


def register_topics(logger, with_inputs=True, with_diagnostics=False, resolve=topics.absolute):
    """
    Register the live node's topics (and QoS) with an McapLogger.

    with_inputs: also the three input topics, as the node records what it takes.

    resolve(relative name) gives the recorded name: the root namespace by default, a
    node's Node.resolve_topic_name for its namespace and remappings.
    with_diagnostics: also /diagnostics and the node's skirt/status (the live node).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure
    from skirt_msgs.msg import CrankAngle, CrankPressureBlock, CycleSummary, FilmField
    from skirt_msgs.msg import SkirtState
    from skirt_ros import node_status
    from skirt_ros.qos import CYCLE_QOS, DIAGNOSTICS_QOS, OUTPUT_QOS
    if with_inputs:
        logger.register(resolve(topics.CRANK_ANGLE), CrankAngle, qos_profile_sensor_data)
        logger.register(resolve(topics.CYLINDER_PRESSURE), FluidPressure,
                        qos_profile_sensor_data)
        logger.register(resolve(topics.CRANK_PRESSURE_BLOCK), CrankPressureBlock,
                        qos_profile_sensor_data)
    logger.register(resolve(topics.STATE), SkirtState, OUTPUT_QOS)
    logger.register(resolve(topics.FILM), FilmField, OUTPUT_QOS)
    logger.register(resolve(topics.CYCLE), CycleSummary, CYCLE_QOS)
    if with_diagnostics:
        logger.register(topics.DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
        logger.register(resolve(topics.STATUS), DiagnosticStatus, node_status.STATUS_QOS)


class LogClock:
    """Log time of the offline MCAP sink: the log time of the input that released the step."""

    def __init__(self):
        self.now_ns = 0

    def __call__(self):
        return self.now_ns


def run_offline(simulation, input_path, output_path=None, *, stepper=None, sinks=(),
                film_every_n_steps=1, crank_topic=CRANK_TOPIC, pressure_topic=PRESSURE_TOPIC,
                chunk_size_bytes=1 << 20):
    """
    Run simulation on a log's inputs; hand each step to sinks; return the number of steps.

    With output_path, an MCAP sink writes the live node's topics there too, with the
    input samples copied in log-time order. The film goes out as the live node sends
    it (core/sinks.SinkList: every film_every_n_steps steps, not for an invalid step).
    The caller closes its own sinks.
    """
    from skirt_ros.io.mcap_log import McapLogger
    from skirt_ros.io.mcap_sink import McapSink
    from skirt_ros.io.output_cdr import OutputEncoder
    from skirt_ros.step_judge import StepJudge
    samples = list(read_engine_inputs(input_path, crank_topic, pressure_topic))
    clock = LogClock()
    logger = None
    outputs = list(sinks)
    if output_path is not None:
        # Offline, nothing may be dropped: a queue as large as the whole run.
        logger = McapLogger(output_path, chunk_size_bytes=chunk_size_bytes,
                            queue_size=max(1000, 8 * len(samples)))
        register_topics(logger)
        outputs.append(McapSink(logger, OutputEncoder(), clock=clock))
    judge = StepJudge(simulation.config.piston.radial_clearance_m, simulation.profile_m)
    fan_out = SinkList(outputs, film_every_n_steps=film_every_n_steps, film_valid=judge)
    inputs = _InputCopy(logger, samples)
    n = 0
    try:
        for sample, request, result, summary in offline_steps(simulation, samples, stepper):
            inputs.up_to(sample.log_time_ns)
            clock.now_ns = sample.log_time_ns
            fan_out.on_step(result, request.stamp_ns)
            if summary is not None:
                fan_out.on_cycle(summary, request.stamp_ns)
            n += 1
        inputs.up_to(None)
    finally:
        if logger is not None:
            logger.close(timeout_s=600.0)
    if logger is not None and logger.error:
        raise OSError(logger.error)
    if logger is not None and logger.messages_dropped:
        raise RuntimeError(f'{output_path}: {logger.messages_dropped} messages dropped')
    return n


class _InputCopy:
    """Copies the input samples into the output log, in log-time order (none without one)."""

    def __init__(self, logger, samples):
        self.logger = logger
        self.samples = iter(samples if logger is not None else ())
        self.pending = next(self.samples, None)

    def up_to(self, log_time_ns):
        """Write the samples logged at or before log_time_ns (all of them for None)."""
        while self.pending is not None and (log_time_ns is None
                                            or self.pending.log_time_ns <= log_time_ns):
            p = self.pending
            self.logger.write(TOPIC_OF_KIND[p.kind], p.message, p.log_time_ns, p.stamp_ns)
            self.pending = next(self.samples, None)
