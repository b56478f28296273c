"""io.mcap_read on logs we did not write: rosbag2 bag directories (by rosbags' writer)."""

import pytest
from rclpy.qos import ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness
from rosbags.interfaces import QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from skirt_ros.cli.replay import qos_from_record
from skirt_ros.io import mcap_read, msg_schema

INFINITE = QosTime(sec=9223372036, nsec=854775807)
# What Fast DDS reports for a sensor-data publisher, as `ros2 bag record` stores it.
RECORDED_QOS = Qos(QosHistory.UNKNOWN, 0, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
                   INFINITE, INFINITE, QosLiveliness.AUTOMATIC, INFINITE, False)
N = 50


def write_bag(path, version):
    """Write a rosbag2 bag directory (mcap storage) of N FluidPressure messages."""
    store = get_typestore(Stores.ROS2_JAZZY)
    fluid = store.types['sensor_msgs/msg/FluidPressure']
    header = store.types['std_msgs/msg/Header']
    time_msg = store.types['builtin_interfaces/msg/Time']
    with Writer(path, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/engine/cylinder_pressure', fluid.__msgtype__,
                                     typestore=store, offered_qos_profiles=[RECORDED_QOS])
        for i in range(N):
            msg = fluid(header(time_msg(sec=100 + i, nanosec=7), 'cyl'), 1e5 + i, 0.0)
            writer.write(conn, 5_000_000_000 + i * 1_000_000,
                         store.serialize_cdr(msg, fluid.__msgtype__))
    return store


@pytest.mark.parametrize('version', [8, 9])
def test_reads_a_rosbag2_directory(tmp_path, version):
    bag = tmp_path / 'bag'
    write_bag(bag, version)
    (info,) = mcap_read.read_topics(bag).values()
    assert info.topic == '/engine/cylinder_pressure'
    assert info.type_name == 'sensor_msgs/msg/FluidPressure'
    assert info.message_count == N
    qos = qos_from_record(info.qos_profiles)
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT and qos.depth == 10
    got = list(mcap_read.read_messages(bag))
    assert [m.log_time_ns for m in got] == [5_000_000_000 + i * 1_000_000 for i in range(N)]
    decoded = [m.decode() for m in got]
    assert [d.fluid_pressure for d in decoded] == [1e5 + i for i in range(N)]
    assert [(d.header.stamp.sec, d.header.frame_id) for d in decoded] == \
        [(100 + i, 'cyl') for i in range(N)]


def test_type_hash_equals_rosbags_rihs01():
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in ('sensor_msgs/msg/FluidPressure', 'diagnostic_msgs/msg/DiagnosticArray',
                 'std_msgs/msg/Header'):
        assert msg_schema.type_hash(name) == store.hash_rihs01(name)


def test_foreign_files_are_clear_errors(tmp_path):
    (tmp_path / 'x.mcap').write_bytes(b'hello world, not mcap')
    with pytest.raises(mcap_read.McapReadError, match='not an MCAP file'):
        mcap_read.read_topics(tmp_path / 'x.mcap')
    (tmp_path / 'empty_bag').mkdir()
    with pytest.raises(mcap_read.McapReadError, match='without .mcap files'):
        mcap_read.read_topics(tmp_path / 'empty_bag')
    with pytest.raises(mcap_read.McapReadError, match='not installed'):
        mcap_read.message_class('nosuch_msgs/msg/Thing')
