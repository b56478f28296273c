"""Conversions between the core's StepResult / CycleSummary and skirt_msgs messages."""

import array

from builtin_interfaces.msg import Time
import numpy as np
from skirt_msgs.msg import CycleSummary as CycleSummaryMsg
from skirt_msgs.msg import FilmField
from skirt_msgs.msg import SkirtState

from skirt_ros.core.results import CYCLE_SCALAR_NAMES
from skirt_ros.core.results import CycleSummary
from skirt_ros.core.results import FIELD_ARRAY_NAMES
from skirt_ros.core.results import STATE_SCALAR_NAMES
from skirt_ros.core.results import STATE_TEXT_NAMES
from skirt_ros.core.results import StepResult

COORDINATE_NAMES = ('axial_position_m', 'theta_rad')
NS_PER_S = 1_000_000_000

# rosidl field type -> Python type its generated setter accepts (numpy scalars are refused).
_PY_TYPES = {'boolean': bool, 'double': float, 'float': float,
             'uint8': int, 'uint16': int, 'uint32': int, 'uint64': int,
             'int8': int, 'int16': int, 'int32': int, 'int64': int, 'string': str}


def _casts(msg_type, names):
    """Map each field name to the Python type that msg_type's setter needs."""
    types = msg_type.get_fields_and_field_types()
    return {name: _PY_TYPES[types[name]] for name in names}


_STATE_CASTS = _casts(SkirtState, STATE_SCALAR_NAMES + STATE_TEXT_NAMES)
_CYCLE_CASTS = _casts(CycleSummaryMsg, CYCLE_SCALAR_NAMES)


def time_from_ns(ns):
    """Return a builtin_interfaces/Time for ns nanoseconds since the epoch (ns >= 0)."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f'time_from_ns: {ns} ns is negative; builtin_interfaces/Time is >= 0')
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def time_to_ns(stamp):
    """Return the nanoseconds of a builtin_interfaces/Time (or any object with sec, nanosec)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _header(msg, stamp, frame_id):
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


def step_to_state_msg(result: StepResult, stamp, frame_id='') -> SkirtState:
    """Build a SkirtState from a StepResult's scalars and texts, stamped with stamp."""
    msg = _header(SkirtState(), stamp, frame_id)
    for name, cast in _STATE_CASTS.items():
        setattr(msg, name, cast(getattr(result, name)))
    return msg


def _float_array(values, typecode, dtype):
    """Copy values into an array.array (the fast path of the generated setters)."""
    out = array.array(typecode)
    out.frombytes(np.ascontiguousarray(values, dtype=dtype).tobytes())
    return out


def step_to_film_msg(result: StepResult, stamp, frame_id='') -> FilmField:
    """Build a FilmField from a StepResult's grid and fields (float32, row-major)."""
    axial = np.asarray(result.axial_position_m, dtype=np.float64).ravel()
    theta = np.asarray(result.theta_rad, dtype=np.float64).ravel()
    shape = (axial.size, theta.size)
    msg = _header(FilmField(), stamp, frame_id)
    msg.cycle = int(result.cycle)
    msg.crank_angle_deg = float(result.crank_angle_deg)
    msg.n_axial, msg.n_circumferential = shape
    msg.axial_position_m = _float_array(axial, 'd', np.float64)
    msg.theta_rad = _float_array(theta, 'd', np.float64)
    for name in FIELD_ARRAY_NAMES:
        values = np.asarray(getattr(result, name))
        if values.shape != shape:
            raise ValueError(
                f'step_to_film_msg: {name} has shape {values.shape}, expected {shape} '
                '(len(axial_position_m), len(theta_rad))')
        setattr(msg, name, _float_array(values, 'f', np.float32))
    return msg


def cycle_to_msg(summary: CycleSummary, stamp, frame_id='') -> CycleSummaryMsg:
    """Build a skirt_msgs/CycleSummary from the core's CycleSummary."""
    msg = _header(CycleSummaryMsg(), stamp, frame_id)
    for name, cast in _CYCLE_CASTS.items():
        setattr(msg, name, cast(getattr(summary, name)))
    return msg


def state_msg_to_dict(msg):
    """Return a SkirtState's scalars and texts (less header) by StepResult field name."""
    return {name: cast(getattr(msg, name)) for name, cast in _STATE_CASTS.items()}


def film_msg_to_arrays(msg):
    """Return a FilmField's coordinates (float64) and (n_axial, n_circ) fields (float32)."""
    shape = (int(msg.n_axial), int(msg.n_circumferential))
    out = {
        'axial_position_m': np.array(msg.axial_position_m, dtype=np.float64),
        'theta_rad': np.array(msg.theta_rad, dtype=np.float64),
    }
    for name, size in zip(COORDINATE_NAMES, shape):
        if out[name].size != size:
            raise ValueError(f'film_msg_to_arrays: {name} has {out[name].size} values, '
                             f'expected {size}')
    for name in FIELD_ARRAY_NAMES:
        values = np.array(getattr(msg, name), dtype=np.float32)
        if values.size != shape[0] * shape[1]:
            raise ValueError(f'film_msg_to_arrays: {name} has {values.size} values, expected '
                             f'n_axial * n_circumferential = {shape[0] * shape[1]}')
        out[name] = values.reshape(shape)
    return out


def cycle_msg_to_summary(msg) -> CycleSummary:
    """Rebuild the core's CycleSummary from a skirt_msgs/CycleSummary."""
    return CycleSummary(**{name: cast(getattr(msg, name)) for name, cast in _CYCLE_CASTS.items()})
