"""io.msg_schema: schema text byte-equal to rosbag2's layout; type hashes equal rclpy's."""

from pathlib import Path
import sys

from mcap_ros2._dynamic import generate_dynamic
import pytest

from skirt_ros.io import msg_schema

SHARE = Path(sys.prefix, 'share')
RULE = '=' * 80


def msg_file(pkg, name):
    return (SHARE / pkg / 'msg' / f'{name}.msg').read_text()


def rosbag2_layout(root, *deps):
    r"""Root .msg text, then '\\n' + 80 '=' + '\\nMSG: <name>\\n' + text for each dependency."""
    text = msg_file(*root)
    for pkg, name in deps:
        text += f'\n{RULE}\nMSG: {pkg}/{name}\n' + msg_file(pkg, name)
    return text


def test_fluid_pressure_text_is_rosbag2_layout():
    expected = rosbag2_layout(('sensor_msgs', 'FluidPressure'),
                              ('std_msgs', 'Header'), ('builtin_interfaces', 'Time'))
    assert msg_schema.full_text('sensor_msgs/msg/FluidPressure') == expected
    # The short form of the name resolves to the same text.
    assert msg_schema.full_text('sensor_msgs/FluidPressure') == expected


@pytest.mark.parametrize('name', ['CrankAngle', 'SkirtState', 'FilmField', 'CycleSummary'])
def test_skirt_msgs_text_is_rosbag2_layout(name):
    expected = rosbag2_layout(('skirt_msgs', name),
                              ('std_msgs', 'Header'), ('builtin_interfaces', 'Time'))
    assert msg_schema.full_text(f'skirt_msgs/msg/{name}') == expected


def test_diagnostics_dependencies_depth_first_in_sorted_order():
    # DiagnosticArray -> DiagnosticStatus -> KeyValue (nested first), then Header -> Time.
    expected = rosbag2_layout(('diagnostic_msgs', 'DiagnosticArray'),
                              ('diagnostic_msgs', 'DiagnosticStatus'),
                              ('diagnostic_msgs', 'KeyValue'),
                              ('std_msgs', 'Header'), ('builtin_interfaces', 'Time'))
    assert msg_schema.full_text('diagnostic_msgs/msg/DiagnosticArray') == expected


def test_each_dependency_appears_once():
    text = msg_schema.full_text('diagnostic_msgs/msg/DiagnosticArray')
    names = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(names) == len(set(names)) == 4


def test_text_parses_with_an_independent_ros2msg_parser():
    types = generate_dynamic('skirt_msgs/msg/SkirtState',
                             msg_schema.full_text('skirt_msgs/msg/SkirtState'))
    assert 'skirt_msgs/msg/SkirtState' in types


def test_unknown_type_is_a_clear_error():
    with pytest.raises(msg_schema.SchemaError, match='NoSuchType.msg'):
        msg_schema.full_text('sensor_msgs/msg/NoSuchType')
    with pytest.raises(msg_schema.SchemaError, match='invalid message type name'):
        msg_schema.full_text('FluidPressure')


def test_type_hash_unknown_is_empty():
    assert msg_schema.type_hash('sensor_msgs/msg/NoSuchType') == ''


def test_type_hashes_equal_what_rclpy_advertises(ros_context):
    import rclpy
    from sensor_msgs.msg import FluidPressure
    from skirt_msgs.msg import CrankAngle, FilmField, SkirtState

    node = rclpy.create_node('schema_hash_probe', context=ros_context)
    try:
        for i, cls in enumerate((FluidPressure, CrankAngle, SkirtState, FilmField)):
            topic = f'/hash_probe_{i}'
            node.create_publisher(cls, topic, 1)
            (info,) = node.get_publishers_info_by_topic(topic)
            name = msg_schema.type_name_of(cls)
            assert msg_schema.type_hash(name) == str(info.topic_type_hash)
            assert msg_schema.type_hash(name).startswith('RIHS01_')
    finally:
        node.destroy_node()
