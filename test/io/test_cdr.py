"""The raw CDR of CrankAngle and FluidPressure against rclpy's own (de)serialization."""

import math
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle

from skirt_ros.io import cdr
from skirt_ros.io.messages import time_from_ns, time_to_ns

# frame ids of every length mod 8, so the float64s start at every padding
FRAME_IDS = ['', 'a', 'ab', 'abc', 'abcd', 'abcde', 'abcdef', 'abcdefg', 'crankshaft']
STAMPS_NS = [1, 999_999_999, 1_000_000_000, 1_765_000_000_123_456_789, 2**31 * 10**9 - 1]


def crank(stamp_ns, frame_id, angle=123.25, speed=-0.0, cycle=4_000_000_000):
    msg = CrankAngle(angle_deg=angle, speed_rpm=speed, cycle=cycle)
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    return msg


def pressure(stamp_ns, frame_id, value=2.5e7, variance=3.0):
    msg = FluidPressure(fluid_pressure=value, variance=variance)
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    return msg


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('stamp_ns', STAMPS_NS)
def test_read_gives_what_rclpy_serialized(frame_id, stamp_ns):
    for angle, speed in ((0.0, 1000.0), (719.999, -1.0), (math.inf, 1e300)):
        data = serialize_message(crank(stamp_ns, frame_id, angle, speed))
        assert cdr.read_crank_angle(data) == (stamp_ns, angle, speed)
    data = serialize_message(pressure(stamp_ns, frame_id))
    assert cdr.read_fluid_pressure(data) == (stamp_ns, 2.5e7)
    nan = cdr.read_fluid_pressure(serialize_message(pressure(stamp_ns, frame_id, math.nan)))
    assert nan[0] == stamp_ns and math.isnan(nan[1])


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('stamp_ns', STAMPS_NS)
def test_written_samples_are_what_rclpy_reads_and_as_long_as_its_own(frame_id, stamp_ns):
    data = cdr.crank_angle_writer(frame_id).pack(stamp_ns, 361.5, 6000.0, 7)
    msg = deserialize_message(data, CrankAngle)
    assert (time_to_ns(msg.header.stamp), msg.header.frame_id, msg.angle_deg, msg.speed_rpm,
            msg.cycle) == (stamp_ns, frame_id, 361.5, 6000.0, 7)
    reference = serialize_message(crank(stamp_ns, frame_id, 361.5, 6000.0, 7))
    assert len(data) == len(reference)
    data = cdr.fluid_pressure_writer(frame_id).pack(stamp_ns, 1.25e5, 0.5)
    msg = deserialize_message(data, FluidPressure)
    assert (time_to_ns(msg.header.stamp), msg.header.frame_id, msg.fluid_pressure,
            msg.variance) == (stamp_ns, frame_id, 1.25e5, 0.5)
    assert len(data) == len(serialize_message(pressure(stamp_ns, frame_id)))


def test_big_endian_data_goes_through_rclpy():
    # The same CrankAngle in big-endian CDR (encapsulation 00 00), written by hand.
    name = b'crankshaft\x00'
    pad = -(12 + len(name)) % 8
    data = struct.pack(f'>4siII{len(name)}s{pad}xddI', b'\x00\x00\x00\x00', 5, 7, len(name),
                       name, 12.5, 3000.0, 1)
    assert cdr.read_crank_angle(data) == (5 * 10**9 + 7, 12.5, 3000.0)


def test_a_short_buffer_is_refused_by_rclpy_not_misread():
    data = serialize_message(crank(10**9, 'crankshaft'))[:-12]
    with pytest.raises(Exception):  # noqa: B017 rclpy raises its own error types
        cdr.read_crank_angle(data)
