"""io.mcap_log: what we write, independent readers (rosbags, mcap_ros2) read back exactly."""

from pathlib import Path
import subprocess
import sys
import textwrap

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CycleSummary, FilmField, SkirtState
from skirt_ros.io import mcap_log, msg_schema
from skirt_ros.io.mcap_log import McapLogger
import yaml

SKIRT_MSGS = Path(sys.prefix, 'share', 'skirt_msgs', 'msg')
N = 300
T0_NS = 1_700_000_000_000_000_000


def jazzy_typestore():
    """Return rosbags' Jazzy typestore plus skirt_msgs, registered from the installed .msg text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(SKIRT_MSGS.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'skirt_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def crank(i):
    return stamp(CrankAngle(angle_deg=(i * 1.5) % 720.0, speed_rpm=1000.0 + i, cycle=i // 480),
                 T0_NS + i * 250_000)


def pressure(i):
    msg = FluidPressure(fluid_pressure=1.0e5 + 37.0 * i, variance=0.5 * i)
    msg.header.frame_id = 'cylinder'
    return stamp(msg, T0_NS + i * 250_000 + 1)


def film(i):
    rng = np.random.default_rng(i)
    msg = FilmField(cycle=i, crank_angle_deg=5.0 * i, n_axial=3, n_circumferential=4)
    msg.axial_position_m = rng.uniform(0, 0.03, 3).tolist()
    msg.theta_rad = rng.uniform(0, 6, 4).tolist()
    msg.film_thickness_m = rng.uniform(1e-6, 2e-5, 12).astype(np.float32).tolist()
    msg.fill_fraction = rng.uniform(0, 1, 12).astype(np.float32).tolist()
    return stamp(msg, T0_NS + i * 1_000_000)


def state(i):
    msg = SkirtState(cycle=i, crank_angle_deg=5.0 * i, friction_force_n=-3.25 * i,
                     moft_m=1e-6 * (i + 1), solver_iterations=i % 7, converged=i % 3 != 0)
    return stamp(msg, T0_NS + i * 1_000_000)


def cycle(i):
    msg = CycleSummary(cycle=i, fmep_pa=1.5e4 + i, periodic_residual=float('nan') if i == 0
                       else 1.0 / i, periodic=i > 5)
    return stamp(msg, T0_NS + i * 1_000_000 + 3)


def diagnostics(i):
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='skirt_solver: mcap',
                              message=f'step {i}',
                              values=[KeyValue(key='dropped', value=str(i))])
    return stamp(DiagnosticArray(status=[status]), T0_NS + i * 1_000_000 + 2)


STREAMS = {
    '/engine/crank_angle': (CrankAngle, crank, qos_profile_sensor_data),
    '/engine/cylinder_pressure': (FluidPressure, pressure, qos_profile_sensor_data),
    '/skirt/film': (FilmField, film, QoSProfile(depth=10)),
    '/skirt/state': (SkirtState, state, QoSProfile(depth=10)),
    '/skirt/cycle': (CycleSummary, cycle, QoSProfile(depth=10)),
    '/diagnostics': (DiagnosticArray, diagnostics, QoSProfile(depth=10)),
}


def field_values(msg):
    """Plain (nested) values of an rclpy, rosbags or mcap_ros2 message, for equality."""
    if isinstance(msg, np.generic):
        msg = msg.item()
    if isinstance(msg, float) and msg != msg:
        return 'nan'    # so that a NaN written compares equal to the NaN read
    if isinstance(msg, (bool, int, float, str)):
        return msg
    if isinstance(msg, bytes):  # rclpy gives a 'byte' field as one byte
        return msg[0] if len(msg) == 1 else list(msg)
    if isinstance(msg, (list, tuple, np.ndarray)) or type(msg).__name__ == 'array':
        return [field_values(v) for v in msg]
    if hasattr(msg, 'get_fields_and_field_types'):
        names = list(msg.get_fields_and_field_types())
    else:
        names = [n for n in getattr(msg, '__dataclass_fields__', None) or msg.__slots__
                 if not n.startswith('_') and not n.isupper()]  # no constants
    return {n: field_values(getattr(msg, n)) for n in names}


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    """Write a log of N messages per topic (chunks of 8 KiB); return (path, expected per topic)."""
    path = tmp_path_factory.mktemp('mcap') / 'run.mcap'
    log = McapLogger(path, chunk_size_bytes=8192, flush_interval_s=0.05)
    expected = {}
    for topic, (cls, make, qos) in STREAMS.items():
        log.register(topic, cls, qos_profile=qos)
        expected[topic] = []
    for i in range(N):
        for topic, (cls, make, qos) in STREAMS.items():
            msg = make(i)
            receive_ns = T0_NS + i * 1_000_000 + len(expected[topic])
            publish_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert log.write(topic, msg, receive_ns)
            expected[topic].append((receive_ns, publish_ns, field_values(msg)))
    log.close()
    assert log.error is None and log.messages_dropped == 0
    assert log.messages_written == N * len(STREAMS)
    return path, expected


def test_rosbags_reads_every_message_to_the_values_written(written):
    path, expected = written
    got = {topic: [] for topic in expected}
    store = jazzy_typestore()
    with AnyReader([path], default_typestore=store) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == \
            {t: N for t in expected}
        for conn, log_ns, raw in reader.messages():
            got[conn.topic].append((log_ns, field_values(reader.deserialize(raw, conn.msgtype))))
    for topic, items in expected.items():
        assert [(t, v) for t, _, v in items] == got[topic], topic


def test_mcap_ros2_decodes_every_message_with_both_times(written):
    path, expected = written
    got = {topic: [] for topic in expected}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=True):
            got[channel.topic].append(
                (message.log_time, message.publish_time, field_values(decoded)))
    for topic, items in expected.items():
        assert got[topic] == items, topic


def test_file_layout_is_rosbag2s(written):
    path, _ = written
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    assert len(summary.chunk_indexes) > 10
    assert summary.statistics.message_count == N * len(STREAMS)
    by_topic = {c.topic: c for c in summary.channels.values()}
    pressure_qos = yaml.safe_load(by_topic['/engine/cylinder_pressure']
                                  .metadata['offered_qos_profiles'])
    assert pressure_qos[0]['reliability'] == 'best_effort'
    assert pressure_qos[0]['history'] == 'keep_last' and pressure_qos[0]['depth'] == 5
    film_qos = yaml.safe_load(by_topic['/skirt/film'].metadata['offered_qos_profiles'])
    assert film_qos[0]['reliability'] == 'reliable' and film_qos[0]['depth'] == 10
    assert by_topic['/engine/cylinder_pressure'].metadata['topic_type_hash'] == \
        'RIHS01_22dfb2b145a0bd5a31a1ac3882a1b32148b51d9b2f3bab250290d66f3595bc32'
    bag = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['message_count'] == N * len(STREAMS)
    assert {t['topic_metadata']['name']: t['message_count']
            for t in bag['topics_with_message_count']} == {t: N for t in STREAMS}
    types = {t['topic_metadata']['name']: t['topic_metadata']['type']
             for t in bag['topics_with_message_count']}
    assert types['/engine/crank_angle'] == 'skirt_msgs/msg/CrankAngle'
    assert bag['files'][0]['path'] == 'run.mcap'


def test_a_split_log_is_finished_pieces_that_read_as_the_messages_written(tmp_path):
    """split_size_bytes: each piece finished and whole on its own; together, every message."""
    path = tmp_path / 'run.mcap'
    (tmp_path / 'run.mcap').write_bytes(b'an earlier run')    # rotated first, as ever
    log = McapLogger(path, chunk_size_bytes=4096, flush_interval_s=0.01, split_size_bytes=20000)
    log.register('/engine/cylinder_pressure', FluidPressure, qos_profile_sensor_data)
    log.register('/skirt/state', SkirtState, QoSProfile(depth=10))
    sent = []
    for i in range(6000):
        topic = '/skirt/state' if i % 3 == 0 else '/engine/cylinder_pressure'
        msg = SkirtState(crank_angle_deg=float(i)) if i % 3 == 0 else pressure(i)
        assert log.write(topic, msg, T0_NS + i)
        sent.append((topic, T0_NS + i))
    log.close()
    assert log.error is None and log.messages_dropped == 0
    assert log.rotated_to == str(tmp_path / 'run.1.mcap')
    pieces = log.pieces + [str(path)]
    assert log.pieces == [str(tmp_path / f'run.{k}.mcap') for k in range(2, len(pieces) + 1)]
    assert len(pieces) >= 12       # run.10.mcap and on: ordered by number, not by name
    read = []
    for piece in pieces:
        with open(piece, 'rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()      # finished: a summary, both channels
            assert summary is not None and summary.statistics is not None
            assert {c.topic for c in summary.channels.values()} == {
                '/engine/cylinder_pressure', '/skirt/state'}
            got = [(c.topic, m.log_time) for _, c, m in reader.iter_messages()]
            assert summary.statistics.message_count == len(got) > 0
            meta = yaml.safe_load(dict(next(reader.iter_metadata()).metadata)[
                'serialized_metadata'])
            assert meta['message_count'] == len(got)
        read += got
        if piece != pieces[-1]:
            assert Path(piece).stat().st_size < 20000 + 2 * 4096 + 8192
    assert read == sent
    assert log.messages_written == len(sent)
    # A directory of the pieces reads in the order they were written (run.mcap last).
    from skirt_ros.io import mcap_read
    (tmp_path / 'run.1.mcap').unlink()
    assert [str(f) for f in mcap_read.log_files(tmp_path)] == pieces
    assert [(m.topic, m.log_time_ns) for m in mcap_read.read_messages(tmp_path)] == sent


def test_full_queue_drops_and_counts_them(tmp_path):
    log = McapLogger(tmp_path / 'q.mcap', queue_size=1)
    log.register('/engine/cylinder_pressure', FluidPressure)
    accepted = [i for i in range(5000)
                if log.write('/engine/cylinder_pressure', pressure(i), T0_NS + i)]
    log.close()
    assert log.messages_written == len(accepted)
    assert log.messages_dropped == 5000 - len(accepted) > 0
    with open(tmp_path / 'q.mcap', 'rb') as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages()]
    assert times == [T0_NS + i for i in accepted]


def test_unregistered_topic_and_bad_arguments_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match='compression'):
        McapLogger(tmp_path / 'a.mcap', compression='lz5')
    with pytest.raises(ValueError, match='flush_interval_s'):
        McapLogger(tmp_path / 'a.mcap', flush_interval_s=0)
    log = McapLogger(tmp_path / 'a.mcap')
    with pytest.raises(ValueError, match='not registered'):
        log.write('/nowhere', pressure(0), 0)
    log.close()


def test_unwritable_path_is_an_error_state_not_an_exception(tmp_path):
    log = McapLogger(tmp_path / 'missing_dir' / 'x.mcap')
    assert not log.ok and 'x.mcap' in log.error and 'No such file' in log.error
    log.register('/engine/cylinder_pressure', FluidPressure)
    assert not log.write('/engine/cylinder_pressure', pressure(0), T0_NS)
    assert log.status()['messages_dropped'] == 1
    log.close()


FULL_DISK_CHILD = textwrap.dedent("""
    import resource, signal, sys, time
    from sensor_msgs.msg import FluidPressure
    from skirt_ros.io.mcap_log import McapLogger
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # write() then fails with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
    log = McapLogger(sys.argv[1], chunk_size_bytes=1000, flush_interval_s=0.01)
    log.register('/p', FluidPressure)
    for i in range(3000):
        log.write('/p', FluidPressure(fluid_pressure=float(i)), 10**9 + i)
        time.sleep(0.0002)
    log.close()
    print('alive', log.messages_written, log.messages_dropped, repr(log.error))
""")


def test_full_disk_sets_error_keeps_running_and_file_stays_readable(tmp_path):
    path = tmp_path / 'full.mcap'
    out = subprocess.run([sys.executable, '-c', FULL_DISK_CHILD, str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    alive, written, dropped, error = out.stdout.split(maxsplit=3)
    assert alive == 'alive' and int(written) + int(dropped) == 3000 and int(dropped) > 0
    assert 'write failed' in error and 'File too large' in error
    assert path.stat().st_size <= 20000
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        values = [reader.deserialize(raw, c.msgtype).fluid_pressure
                  for c, _, raw in reader.messages()]
    # Every chunk written before the disk filled, none torn: a gapless prefix.
    assert len(values) > 100 and values == [float(i) for i in range(len(values))]


def test_qos_yaml_matches_rosbag2_keys():
    (item,) = yaml.safe_load(mcap_log.qos_profiles_yaml([qos_profile_sensor_data]))
    assert list(item) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                          'lifespan', 'liveliness', 'liveliness_lease_duration',
                          'avoid_ros_namespace_conventions']
    assert item['deadline'] == {'sec': 0, 'nsec': 0}
    assert mcap_log.qos_profiles_yaml([]) == ''


def test_unfinished_file_is_in_log_time_order_for_unindexed_readers(tmp_path):
    """Messages are sorted per chunk; one older than a written chunk is raised to its end."""
    path = tmp_path / 'order.mcap'
    writer = mcap_log.McapFileWriter(path)
    name = 'sensor_msgs/msg/FluidPressure'
    sid = writer.add_schema(name, 'ros2msg', msg_schema.full_text(name).encode())
    cid = writer.add_channel('/p', sid, 'cdr', {})
    from rclpy.serialization import serialize_message
    for value, log_ns in ((5.0, 5000), (3.0, 3000), (4.0, 4000)):
        writer.add_message(cid, 0, log_ns, log_ns, serialize_message(pressure_value(value)))
    writer.flush_chunk()
    writer.add_message(cid, 0, 2000, 2000, serialize_message(pressure_value(2.0)))
    writer.flush_chunk()
    writer.abandon()     # as if killed: no summary
    assert writer.log_times_raised == 1
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        got = [(t, reader.deserialize(raw, c.msgtype).fluid_pressure)
               for c, t, raw in reader.messages()]
    assert got == [(3000, 3.0), (4000, 4.0), (5000, 5.0), (5000, 2.0)]


def pressure_value(value):
    return FluidPressure(fluid_pressure=value)
