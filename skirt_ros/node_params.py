"""
ROS parameters of the nodes, declared from the core's PARAMETERS table.

Each key keeps its dotted name (``grid.n_axial``), its description, unit and range
(a FloatingPointRange / IntegerRange, plus the exact range text in
additional_constraints); keys not marked runtime_changeable are read-only.
"""

from dataclasses import replace
import math
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter as RosParameter

from skirt_ros.core.config import check_value, ConfigError, Parameter, PARAMETERS
from skirt_ros.io.config_file import load_params
from skirt_ros.io.config_file import nearest_key_hint
from skirt_ros.io.config_file import parse_override

# Parameters of the skirt_solver node that are not simulation settings.
SOLVER_NODE_PARAMETERS = (
    Parameter('film_every_n_steps', 1, int, 1, 100000, low_inclusive=True,
              description='publish /skirt/film (and log the film fields to Rerun) every n '
                          'solver steps',
              runtime_changeable=True),
    Parameter('pressure_timeout_s', 0.1, float, 0.0, 60.0, unit='s',
              description='longest wait of a step for its cylinder pressure (crank-stream '
                          'time); after it the step uses the last good pressure'),
    Parameter('max_angle_jump_deg', 90.0, float, 0.0, 359.0, unit='deg',
              description='largest forward crank-angle move between two samples; a larger '
                          'one is rejected as a jump'),
    Parameter('min_speed_rpm', 10.0, float, 0.0, 1e5, unit='rpm',
              description='lowest plausible engine speed; below it the last good speed is used'),
    Parameter('max_speed_rpm', 20000.0, float, 0.0, 1e5, unit='rpm',
              description='highest plausible engine speed; above it the last good speed is '
                          'used'),
    Parameter('max_pressure_pa', 3.0e7, float, 0.0, 1e9, unit='Pa',
              description='highest plausible absolute cylinder pressure; a sample above it '
                          'is rejected (pressure_too_high). Peak firing pressures reach '
                          'about 2.5e7 Pa in heavy-duty diesels; common cylinder-pressure '
                          'transducers measure up to 2.5e7-3e7 Pa'),
    Parameter('input_queue_size', 2000, int, 1, 1000000, low_inclusive=True,
              description='history depth of the crank-angle and pressure subscriptions'),
    Parameter('input_poll_period_s', 0.002, float, 0.0, 0.1, unit='s', low_inclusive=True,
              description='rest of the input loop after each callback, so that each wake-up '
                          'takes the samples queued meanwhile (0: wake for every sample); '
                          'keep input_queue_size above the samples of one period'),
    Parameter('step_queue_size', 720, int, 1, 1000000, low_inclusive=True,
              description='steps queued for the solver at most (720: five cycles of 5 deg '
                          'steps, 0.6 s at 1000 rpm, so a slow second of a shared machine '
                          'loses no step); when full, whole cycles are skipped (see '
                          'stepping.StepQueue)'),
    Parameter('solver_process', True, bool,
              description='step the solver in its own process, so that the input '
                          'callbacks and the solver do not share one Python interpreter '
                          'lock (false: in a thread of the node process)'),
    Parameter('solver_cpu', -1, int, -1, 4095, low_inclusive=True, high_inclusive=True,
              description='the CPU the solver process runs on alone: it is pinned there and '
                          'the node to its other CPUs (-1: no pinning, the OS places both); '
                          'needs solver_process true'),
    Parameter('mcap_path', '', str,
              description='MCAP log of inputs and outputs (empty = no log)'),
    Parameter('mcap_log_inputs', True, bool,
              description='also log the crank-angle and pressure inputs to the MCAP file'),
    Parameter('mcap_split_size_mb', 0.0, float, 0.0, 1e7, unit='MB', low_inclusive=True,
              description='split the MCAP log: a file that has grown to this size (1 MB = '
                          '1e6 bytes) is finished and moved to the next numbered name, as on '
                          'a restart (run.mcap -> run.N.mcap), and logging goes on in a new '
                          'file at mcap_path; 0 = one file'),
    Parameter('rerun', 'off', str, choices=('off', 'save', 'serve', 'connect', 'spawn'),
              description='Rerun view: off, save (.rrd file), serve, connect or spawn'),
    Parameter('rerun_target', '', str,
              description='Rerun target: .rrd path (save), URL (connect), host:port (serve)'),
    Parameter('frame_id', 'piston', str,
              description='header.frame_id of the published state, film, cycle and image '
                          'messages (the piston frame of the bench TF tree)'),
    Parameter('film_images', True, bool,
              description='also publish each film field as sensor_msgs/Image (32FC1, SI units) '
                          'on skirt/film_image/<field>, thinned like skirt/film, while the '
                          'topic has a subscriber'),
    Parameter('diagnostics_period_s', 1.0, float, 0.0, 60.0, unit='s',
              description='period of /diagnostics'),
    Parameter('warn_throttle_s', 5.0, float, 0.0, 3600.0, unit='s', low_inclusive=True,
              description='at most one warning per bad-input reason in this time'),
)

_ROS_TYPES = {
    bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(param, choices=None):
    """Build the ParameterDescriptor of one table entry."""
    text = param.description + (f' [{param.unit}]' if param.unit else '')
    desc = ParameterDescriptor(
        name=param.key, type=_ROS_TYPES[param.value_type], description=text,
        additional_constraints=_range_text(param, choices),
        read_only=not param.runtime_changeable)
    low = -math.inf if param.low is None else param.low
    high = math.inf if param.high is None else param.high
    if param.value_type is float and (param.low is not None or param.high is not None):
        desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                        to_value=float(high), step=0.0)]
    elif param.value_type is int and param.low is not None and param.high is not None:
        desc.integer_range = [IntegerRange(from_value=int(math.ceil(low)),
                                           to_value=int(math.floor(high)), step=1)]
    return desc


def _range_text(param, choices):
    if choices:
        return 'one of ' + ', '.join(choices)
    return param.range_text()


def declare(node, params, choices=None):
    """
    Declare params on node; return {key: value} as read (lists as Python lists).

    choices maps keys to the allowed strings when they differ from the table's.
    Raise ConfigError naming the key when a params-file or -p value has the wrong type.
    """
    choices = choices or {}
    values = {}
    for param in params:
        default = list(param.default) if param.value_type is list else param.default
        if default == []:   # rclpy would type an empty list a byte array: give the type only
            default = RosParameter.Type.DOUBLE_ARRAY
        try:
            value = node.declare_parameter(
                param.key, default, descriptor(param, choices.get(param.key))).value
        except Exception as err:  # noqa: B902 rclpy raises several unrelated types here
            raise ConfigError(f'parameter {param.key}: {err}') from None
        values[param.key] = list(value or ()) if param.value_type is list else value
        # The descriptor's ranges are closed; the table's open ends (rate_factor > 0) and
        # choices are checked here, with the key and the range in the message.
        check_value(replace(param, choices=tuple(choices[param.key])) if param.key in choices
                    else param, values[param.key])
    return values


def table_for(prefixes):
    """Return the PARAMETERS entries whose key starts with one of prefixes."""
    return tuple(p for p in PARAMETERS if p.key.startswith(tuple(prefixes)))


def command_line_overrides(argv, params):
    """
    Return the plain ``-p key:=value`` of argv's --ros-args as rclpy Parameters.

    rcl lets a node's own params-file section win over a plain -p; passing these to
    the Node as parameter_overrides makes the command line win, as users expect.
    Integers given for float keys become floats.
    """
    types = {p.key: p.value_type for p in params}
    out = []
    in_ros_args = False
    tokens = list(argv or ())
    for i, token in enumerate(tokens):
        if token == '--ros-args':
            in_ros_args = True
        elif token == '--':
            in_ros_args = False
        elif in_ros_args and token in ('-p', '--param') and i + 1 < len(tokens):
            name, sep, raw = tokens[i + 1].partition(':=')
            if not sep or ':' in name or name not in types:
                continue
            _, value = parse_override(f'{name}={raw}')
            if types[name] is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if types[name] is list:
                try:
                    value = [float(v) for v in value]
                except (TypeError, ValueError):
                    raise ConfigError(f'{name} = {raw}: must be a list of finite '
                                      'numbers') from None
            out.append(RosParameter(name, value=value))
    return out


def check_command_line(argv, node_name):
    """
    Refuse a command line rcl would ignore or fail on, with one clear line (ConfigError).

    A node takes only ROS arguments: ``--params-file`` before ``--ros-args`` would be
    ignored silently, so any non-ROS argument is refused. Each ``--params-file`` must be
    a readable params file (rcl would raise a traceback from rclpy.init).
    """
    tokens = list(argv or ())[1:]
    ros, plain = [], []
    in_ros_args = False
    for token in tokens:
        if token == '--ros-args':
            in_ros_args = True
        elif token == '--':
            in_ros_args = False
        else:
            (ros if in_ros_args else plain).append(token)
    if plain:
        raise ConfigError(f'unexpected argument {plain[0]!r}: the node takes only ROS '
                          'arguments, e.g. --ros-args --params-file FILE -p key:=value')
    for i, token in enumerate(ros):
        if token == '--params-file':
            if i + 1 >= len(ros):
                raise ConfigError('--params-file needs a file name')
            load_params(ros[i + 1], node_name)   # ConfigError: missing, unreadable, bad YAML


def ros_init_error(err):
    """One line of an rclpy.init failure (rcl's text without its source locations)."""
    text = str(err).split(', at /')[0]
    return f'cannot start ROS: {text}'


def init_ros(args, argv, node_name, program):
    """
    Check the command line and run rclpy.init; return 0, or 2 after one line on stderr.

    The start of every node's main(): a refused command line or an rcl failure is
    one line naming the program, never a traceback. Fast DDS gets the packaged
    transport profile first (dds_profile); SIGINT and SIGTERM stop the main thread,
    not rclpy's signal thread (stop_signals).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from skirt_ros import stop_signals
    from skirt_ros.dds_profile import use_packaged_profile
    try:
        check_command_line(argv, node_name)
        use_packaged_profile()
        stop_signals.init_rclpy(args=args)
    except ConfigError as err:
        print(f'{program}: {err}', file=sys.stderr, flush=True)
        return 2
    except rclpy_implementation.RCLError as err:
        print(f'{program}: {ros_init_error(err)}', file=sys.stderr, flush=True)
        return 2
    return 0


# Declared by rclpy itself on every node, so never a typo.
_RCLPY_KEYS = ('use_sim_time', 'start_type_description_service')


def unknown_parameter_warnings(node):
    """
    Return one warning per params-file or -p key that node did not declare.

    rclpy ignores such a key silently, so a typo (grid.n_axal) would run on the
    default; each warning names the nearest declared key, as `skirt sim --set` does.
    Call after declaring every parameter.
    """
    overrides = getattr(node, '_parameter_overrides', {})   # rclpy: params file and -p
    declared = sorted(node.get_parameters_by_prefix(''))
    out = []
    for key in sorted(overrides):
        if node.has_parameter(key) or key in _RCLPY_KEYS or key.startswith('qos_overrides.'):
            continue
        out.append(f'parameter {key!r} is not a parameter of {node.get_name()} and is '
                   f'ignored{nearest_key_hint(key, declared)}')
    return out
