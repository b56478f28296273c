"""
The raw CDR of the two per-sample inputs, skirt_msgs/CrankAngle and sensor_msgs/FluidPressure.

At 1 deg samples the node takes 12,000 of these small messages per second at
1000 rpm (72,000 at 6000 rpm). rclpy's deserialize_message builds a message
object (header, stamp, frame id) for each; the node needs only the stamp and two
numbers, which struct reads from the serialized bytes directly. The virtual
engine writes them the same way instead of building and converting a message
per sample. Layout (XCDR1, as ROS 2 uses): a 4-byte encapsulation header
(``00 01``: little endian), then the fields, each aligned to its size counted
from the end of that header: stamp sec (int32), nanosec (uint32), frame_id
(uint32 length including the NUL, the bytes), then the float64s (and the uint32
cycle of CrankAngle). Anything else (big endian, a short buffer) goes through
rclpy's deserialize_message, so the result never depends on the fast path.
"""

import struct

from rclpy.serialization import deserialize_message
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle

NS_PER_S = 1_000_000_000
_LITTLE_ENDIAN = b'\x00\x01'
_STAMP_AND_LENGTH = struct.Struct('<iII')
_CRANK_FIELDS = struct.Struct('<ddI')
_PRESSURE_FIELDS = struct.Struct('<dd')


def _fields_offset(data):
    """Return (stamp_ns, offset of the first float64) of a little-endian header."""
    sec, nanosec, length = _STAMP_AND_LENGTH.unpack_from(data, 4)
    offset = 12 + length
    offset += -offset % 8
    return sec * NS_PER_S + nanosec, 4 + offset


def read_crank_angle(data):
    """Return (stamp_ns, angle_deg, speed_rpm) of a serialized skirt_msgs/CrankAngle."""
    if data[:2] == _LITTLE_ENDIAN:
        try:
            stamp_ns, offset = _fields_offset(data)
            angle_deg, speed_rpm, _ = _CRANK_FIELDS.unpack_from(data, offset)
            return stamp_ns, angle_deg, speed_rpm
        except struct.error:
            pass
    msg = deserialize_message(data, CrankAngle)
    return msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec, msg.angle_deg, \
        msg.speed_rpm


def read_fluid_pressure(data):
    """Return (stamp_ns, fluid_pressure) of a serialized sensor_msgs/FluidPressure [Pa]."""
    if data[:2] == _LITTLE_ENDIAN:
        try:
            stamp_ns, offset = _fields_offset(data)
            pressure_pa, _ = _PRESSURE_FIELDS.unpack_from(data, offset)
            return stamp_ns, pressure_pa
        except struct.error:
            pass
    msg = deserialize_message(data, FluidPressure)
    return msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec, msg.fluid_pressure


class SampleWriter:
    """
    Serializes CrankAngle or FluidPressure samples of one frame id with one struct.

    The frame id is fixed per writer, so the layout is too: encapsulation header,
    stamp, frame id, padding, then the message's fields.
    """

    def __init__(self, frame_id, fields):
        """fields: 'ddI' (CrankAngle: angle, speed, cycle) or 'dd' (FluidPressure)."""
        name = frame_id.encode() + b'\x00'
        pad = -(12 + len(name)) % 8
        self._prefix = _LITTLE_ENDIAN + b'\x00\x00'
        self._name = name
        self._struct = struct.Struct(f'<4siII{len(name)}s{pad}x{fields}')

    def pack(self, stamp_ns, *values):
        """Return the serialized message at stamp_ns (>= 0) with the given field values."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        return self._struct.pack(self._prefix, sec, nanosec, len(self._name), self._name,
                                 *values)


def crank_angle_writer(frame_id):
    """Return a SampleWriter whose pack(stamp_ns, angle_deg, speed_rpm, cycle) is a CrankAngle."""
    return SampleWriter(frame_id, 'ddI')


def fluid_pressure_writer(frame_id):
    """Return a SampleWriter whose pack(stamp_ns, pressure_pa, variance) is a FluidPressure."""
    return SampleWriter(frame_id, 'dd')
