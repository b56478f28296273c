"""
Offline runs: the solver on recorded engine inputs, without DDS.

`read_engine_inputs` yields the crank-angle and pressure samples of a log in
receive (log-time) order; `offline_steps` feeds them through the node's
`CrankStepper` into a `Simulation`, exactly as the live node does;
`write_offline_outputs` logs inputs and outputs on the live node's topics.
Output log time = log time of the input sample that released the step (the
live node adds its solver lag); publish time = the step's stamp.
"""

from dataclasses import dataclass

from skirt_ros import topics
from skirt_ros.io import mcap_read
from skirt_ros.stepping import CrankStepper, follows_a_gap

# The live node's topics in the root namespace, as logs record them.
CRANK_TOPIC = topics.absolute(topics.CRANK_ANGLE)
PRESSURE_TOPIC = topics.absolute(topics.CYLINDER_PRESSURE)
STATE_TOPIC = topics.absolute(topics.STATE)
FILM_TOPIC = topics.absolute(topics.FILM)
CYCLE_TOPIC = topics.absolute(topics.CYCLE)


@dataclass(frozen=True)
class EngineSample:
    """One recorded input: kind 'crank' (angle, speed) or 'pressure' (pressure)."""

    kind: str
    log_time_ns: int
    stamp_ns: int
    angle_deg: float = 0.0
    speed_rpm: float = 0.0
    pressure_pa: float = 0.0
    message: object = None


def read_engine_inputs(path, crank_topic=CRANK_TOPIC, pressure_topic=PRESSURE_TOPIC):
    """Yield the EngineSample of a log's crank and pressure topics, in log-time order."""
    from skirt_ros.io.messages import time_to_ns
    topics = mcap_read.read_topics(path)
    missing = [t for t in (crank_topic, pressure_topic) if t not in topics]
    if missing:
        raise mcap_read.McapReadError(
            f'{path}: no input topics {missing} (recorded: {sorted(topics)})')
    for m in mcap_read.read_messages(path, [crank_topic, pressure_topic]):
        msg = m.decode()
        stamp_ns = time_to_ns(msg.header.stamp)
        if m.topic == crank_topic:
            yield EngineSample('crank', m.log_time_ns, stamp_ns, angle_deg=msg.angle_deg,
                               speed_rpm=msg.speed_rpm, message=msg)
        else:
            yield EngineSample('pressure', m.log_time_ns, stamp_ns,
                               pressure_pa=msg.fluid_pressure, message=msg)


def offline_steps(simulation, samples, stepper=None):
    """
    Drive simulation with samples through a CrankStepper.

    Yield (sample, StepRequest, StepResult, CycleSummary or None) per solver step.
    """
    stepper = stepper or CrankStepper()
    for sample in samples:
        if sample.kind == 'crank':
            ready = stepper.add_crank(sample.stamp_ns, sample.angle_deg, sample.speed_rpm)
        else:
            ready = stepper.add_pressure(sample.stamp_ns, sample.pressure_pa)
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

    resolve(relative name) gives the recorded name: the root namespace by default, a
    node's Node.resolve_topic_name for its namespace and remappings.
    with_diagnostics: also /diagnostics and the node's skirt/status (the live node).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure
    from skirt_msgs.msg import CrankAngle, CycleSummary, FilmField, SkirtState
    from skirt_ros import node_status
    from skirt_ros.qos import CYCLE_QOS, DIAGNOSTICS_QOS, OUTPUT_QOS
    if with_inputs:
        logger.register(resolve(topics.CRANK_ANGLE), CrankAngle, qos_profile_sensor_data)
        logger.register(resolve(topics.CYLINDER_PRESSURE), FluidPressure,
                        qos_profile_sensor_data)
    logger.register(resolve(topics.STATE), SkirtState, OUTPUT_QOS)
    logger.register(resolve(topics.FILM), FilmField, OUTPUT_QOS)
    logger.register(resolve(topics.CYCLE), CycleSummary, CYCLE_QOS)
    if with_diagnostics:
        logger.register(topics.DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
        logger.register(resolve(topics.STATUS), DiagnosticStatus, node_status.STATUS_QOS)


def write_offline_outputs(logger, steps, samples_logged=(), *, film_every_n_steps=1,
                          frame_id=''):
    """
    Log what offline_steps yields on the live node's topics; return the step count.

    samples_logged: the input samples to copy into the log as well (in order).
    """
    from skirt_ros.io import messages
    n = 0
    inputs = iter(samples_logged)
    pending = next(inputs, None)
    for sample, request, result, summary in steps:
        while pending is not None and pending.log_time_ns <= sample.log_time_ns:
            topic = CRANK_TOPIC if pending.kind == 'crank' else PRESSURE_TOPIC
            logger.write(topic, pending.message, pending.log_time_ns, pending.stamp_ns)
            pending = next(inputs, None)
        stamp = messages.time_from_ns(request.stamp_ns)
        t = sample.log_time_ns
        logger.write(STATE_TOPIC, messages.step_to_state_msg(result, stamp, frame_id), t,
                     request.stamp_ns)
        if n % film_every_n_steps == 0:
            logger.write(FILM_TOPIC, messages.step_to_film_msg(result, stamp, frame_id), t,
                         request.stamp_ns)
        if summary is not None:
            logger.write(CYCLE_TOPIC, messages.cycle_to_msg(summary, stamp, frame_id), t,
                         request.stamp_ns)
        n += 1
    while pending is not None:
        topic = CRANK_TOPIC if pending.kind == 'crank' else PRESSURE_TOPIC
        logger.write(topic, pending.message, pending.log_time_ns, pending.stamp_ns)
        pending = next(inputs, None)
    return n


def run_offline(simulation, input_path, output_path=None, *, stepper=None,
                film_every_n_steps=1, crank_topic=CRANK_TOPIC, pressure_topic=PRESSURE_TOPIC,
                chunk_size_bytes=1 << 20, on_step=None):
    """
    Run simulation on a log's inputs; write the live node's topics to output_path if given.

    on_step(request, result, summary) is called per step. Return the number of steps.
    """
    from skirt_ros.io.mcap_log import McapLogger
    samples = list(read_engine_inputs(input_path, crank_topic, pressure_topic))
    steps = offline_steps(simulation, samples, stepper)
    if on_step is not None:
        steps = _tap(steps, on_step)
    if output_path is None:
        return sum(1 for _ in steps)
    # Offline, nothing may be dropped: a queue as large as the whole run.
    logger = McapLogger(output_path, chunk_size_bytes=chunk_size_bytes,
                        queue_size=max(1000, 8 * len(samples)))
    try:
        register_topics(logger)
        n = write_offline_outputs(logger, steps, samples, film_every_n_steps=film_every_n_steps)
    finally:
        logger.close(timeout_s=600.0)
    if logger.error:
        raise OSError(logger.error)
    if logger.messages_dropped:
        raise RuntimeError(f'{output_path}: {logger.messages_dropped} messages dropped')
    return n


def _tap(steps, on_step):
    for item in steps:
        on_step(*item[1:])
        yield item
