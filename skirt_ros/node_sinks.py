"""
The node's sinks, from its parameters: the MCAP log, Rerun and the ROS publishers.

The log and the Rerun target are opened first, so a path that cannot be written
refuses the start (ConfigError, one line). The publishers and the log share one
encoding of each step (io/output_cdr.py); the SinkList decides the film
(film_every_n_steps, and no film of a step the StepJudge finds invalid).
"""

from skirt_ros.core.config import ConfigError
from skirt_ros.core.geometry import skirt_profile_m
from skirt_ros.core.sinks import SinkList
from skirt_ros.io.mcap_sink import McapSink
from skirt_ros.io.output_cdr import OutputEncoder
from skirt_ros.io.ros_sink import RosSink
from skirt_ros.step_judge import StepJudge


def open_sinks(node, settings, config):
    """Return (McapLogger or None, RerunSink or None, StepJudge, SinkList) of a node."""
    logger = _open_mcap(node, settings, settings['mcap_path'])
    rerun = _open_rerun(node, settings['rerun'], settings['rerun_target'])
    judge = StepJudge(config.piston.radial_clearance_m, skirt_profile_m(config))
    encoder = OutputEncoder(settings['frame_id'])
    mcap_sink = (McapSink(logger, encoder, resolve=node.resolve_topic_name)
                 if logger is not None else None)
    sinks = SinkList([RosSink(node, encoder, settings['film_images']), mcap_sink, rerun],
                     film_every_n_steps=settings['film_every_n_steps'], film_valid=judge)
    return logger, rerun, judge, sinks


def _open_mcap(node, settings, path):
    """Open the MCAP log; ConfigError (the node refuses to start) if it cannot be."""
    if not path:
        return None
    from skirt_ros.io.mcap_log import McapLogger
    from skirt_ros.io.offline import register_topics
    logger = McapLogger(path, split_size_bytes=round(settings['mcap_split_size_mb'] * 1e6))
    if logger.error:
        logger.close()
        raise ConfigError(f'mcap_path = {path!r}: {logger.error}')
    register_topics(logger, with_inputs=settings['mcap_log_inputs'],
                    with_diagnostics=True, resolve=node.resolve_topic_name)
    if logger.rotated_to:
        node.get_logger().warning(f'mcap_path {path} existed: the previous log was '
                                  f'moved to {logger.rotated_to} (logs are never '
                                  'overwritten)')
    node.get_logger().info(f'logging to {path}')
    return logger


def _open_rerun(node, mode, target):
    """Open the Rerun sink; an existing .rrd is moved aside, never overwritten."""
    if mode == 'off':
        return None
    from skirt_ros.io.log_files import rotate_existing
    from skirt_ros.io.rerun_sink import RerunSink
    try:
        if mode == 'save' and target:
            moved = rotate_existing(target)
            if moved:
                node.get_logger().warning(f'rerun_target {target} existed: the previous '
                                          f'recording was moved to {moved}')
        return RerunSink.from_mode(mode, target, announce=node.get_logger().info)
    except (OSError, ValueError, RuntimeError) as err:
        raise ConfigError(f'rerun = {mode}: {err}') from None
