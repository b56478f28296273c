"""
`skirt replay` in a child process into a real subscriber.

Proves: the recorded CDR bytes arrive unchanged, with the recorded intervals / --rate
(tolerance below), only the input topics, remapped, with the recorded reliability;
--start / --duration select the log-time window; --loop repeats it until SIGINT.
"""

import argparse
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock, SkirtState
from skirt_ros.cli import replay as replay_cli
from skirt_ros.io.mcap_log import McapLogger
from skirt_ros.io.mcap_read import read_messages

N = 100
PERIOD_NS = 10_000_000            # 10 ms of log time between samples
T0_NS = 1_750_000_000_000_000_000
# Timing tolerance on a shared 2-core machine: each arrival within 40 ms of its due
# time (relative to the first arrival), the median within 10 ms.
MAX_LAG_S, MEDIAN_LAG_S = 0.040, 0.010
RUNNER = ('import argparse, sys; from skirt_ros.cli import replay; '
          'p = argparse.ArgumentParser(); replay.add_arguments(p); '
          'sys.exit(replay.run(p.parse_args(sys.argv[1:])))')


@pytest.fixture(scope='module')
def log_path(tmp_path_factory):
    """Record crank angle (best effort), pressure (reliable) and an output topic."""
    path = tmp_path_factory.mktemp('replay') / 'bench.mcap'
    log = McapLogger(path, chunk_size_bytes=4096)
    log.register('/engine/crank_angle', CrankAngle, qos_profile_sensor_data)
    log.register('/engine/cylinder_pressure', FluidPressure, QoSProfile(depth=10))
    log.register('/skirt/state', SkirtState, QoSProfile(depth=10))
    for i in range(N):
        t = T0_NS + i * PERIOD_NS
        crank = CrankAngle(angle_deg=float(i % 720), speed_rpm=1000.0, cycle=i // 720)
        crank.header.stamp.sec, crank.header.stamp.nanosec = divmod(t, 10**9)
        log.write('/engine/crank_angle', crank, t)
        log.write('/engine/cylinder_pressure', FluidPressure(fluid_pressure=1e5 + i), t + 1000)
        log.write('/skirt/state', SkirtState(crank_angle_deg=float(i)), t + 2000)
    log.close()
    assert log.messages_written == 3 * N
    return path


class Recorder:
    """Raw subscriptions that note each message's bytes and monotonic arrival time."""

    def __init__(self, context, topics):
        self.node = rclpy.create_node('replay_recorder', context=context)
        self.got = []
        self.lock = threading.Lock()
        for topic, cls in topics.items():
            self.node.create_subscription(
                cls, topic, lambda data, topic=topic: self._on(topic, data),
                QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on(self, topic, data):
        with self.lock:
            self.got.append((topic, bytes(data), time.monotonic()))

    def snapshot(self):
        with self.lock:
            return list(self.got)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def replay(log_path, *args):
    # --delay 1.5: time for the recorder to match the new publishers under load.
    return subprocess.Popen([sys.executable, '-c', RUNNER, str(log_path), '--delay', '1.5', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def by_topic(items):
    """[(topic, data, time)] -> {topic: [(data, time)]}, order kept."""
    out = {}
    for topic, data, t in items:
        out.setdefault(topic, []).append((data, t))
    return out


def expected(log_path, start_ns=None, end_ns=None):
    return [(m.topic, m.data, m.log_time_ns) for m in read_messages(
        log_path, ['/engine/crank_angle', '/engine/cylinder_pressure'], start_ns, end_ns)]


@pytest.fixture
def recorder(ros_context):
    rec = Recorder(ros_context, {'/engine/crank_angle': CrankAngle,
                                 '/bench/pressure': FluidPressure,
                                 '/engine/cylinder_pressure': FluidPressure,
                                 '/engine/crank_pressure_block': CrankPressureBlock,
                                 '/skirt/state': SkirtState})
    yield rec
    rec.close()


def test_replay_reproduces_messages_timing_remap_and_qos(log_path, recorder):
    child = replay(log_path, '--rate', '2',
                   '--remap', '/engine/cylinder_pressure:=/bench/pressure')
    # While it plays, the graph shows the recorded reliability on each topic.
    qos = {}
    deadline = time.monotonic() + 20
    while len(qos) < 2 and time.monotonic() < deadline:
        for topic in ('/engine/crank_angle', '/bench/pressure'):
            infos = recorder.node.get_publishers_info_by_topic(topic)
            if infos:
                qos[topic] = infos[0].qos_profile.reliability
        time.sleep(0.01)
    out, err = child.communicate(timeout=60)
    assert child.returncode == 0, err
    assert qos == {'/engine/crank_angle': ReliabilityPolicy.BEST_EFFORT,
                   '/bench/pressure': ReliabilityPolicy.RELIABLE}

    got, want = by_topic(recorder.snapshot()), by_topic(expected(log_path))
    want['/bench/pressure'] = want.pop('/engine/cylinder_pressure')
    assert {t: [d for d, _ in v] for t, v in got.items()} == \
        {t: [d for d, _ in v] for t, v in want.items()}
    # Arrival times against log time / rate, both relative to the first crank angle.
    wall0, log0 = got['/engine/crank_angle'][0][1], want['/engine/crank_angle'][0][1]
    lags = sorted(abs((g[1] - wall0) - (w[1] - log0) / 2 / 1e9)
                  for t in got for g, w in zip(got[t], want[t]))
    assert len(lags) == 2 * N
    assert lags[-1] < MAX_LAG_S and lags[len(lags) // 2] < MEDIAN_LAG_S, lags[-5:]


def test_start_and_duration_select_the_window(log_path, recorder):
    child = replay(log_path, '--rate', '4', '--start', '0.25', '--duration', '0.3')
    out, err = child.communicate(timeout=60)
    assert child.returncode == 0, err
    start = T0_NS + 250_000_000
    want = expected(log_path, start, start + 300_000_000)
    assert len(want) == 2 * 30
    assert {t: [d for d, _ in v] for t, v in by_topic(recorder.snapshot()).items()} == \
        {t: [d for d, _ in v] for t, v in by_topic(want).items()}


def test_loop_repeats_until_sigint(log_path, recorder):
    child = replay(log_path, '--rate', '4', '--duration', '0.1', '--loop')
    want = [d for t, d, _ in expected(log_path, T0_NS, T0_NS + 100_000_000)
            if t == '/engine/crank_angle']
    assert len(want) == 10

    def crank():
        return [d for t, d, _ in recorder.snapshot() if t == '/engine/crank_angle']

    deadline = time.monotonic() + 30
    while len(crank()) < 3 * len(want) and time.monotonic() < deadline:
        time.sleep(0.02)
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=30)
    assert child.returncode == 0, err
    got = crank()
    assert got[:3 * len(want)] == want * 3


@pytest.mark.parametrize('args, text', [
    (['--remap', 'engine'], 'expected /from:=/to'),
    (['--topics', '/nope'], "topics ['/nope'] not in the log"),
    (['--rate', '0'], 'must be > 0'),
    (['--duration', '-1'], '--duration > 0'),
])
def test_bad_arguments_are_clear_errors(log_path, capsys, args, text):
    parser = argparse.ArgumentParser()
    replay_cli.add_arguments(parser)
    assert replay_cli.run(parser.parse_args([str(log_path), *args])) == 2
    assert text in capsys.readouterr().err


@pytest.fixture(scope='module')
def block_log_path(tmp_path_factory):
    """Record what a node fed by blocks records: empty per-sample channels, the blocks."""
    path = tmp_path_factory.mktemp('replay_blocks') / 'blocks.mcap'
    log = McapLogger(path, chunk_size_bytes=4096)
    log.register('/engine/crank_angle', CrankAngle, qos_profile_sensor_data)
    log.register('/engine/cylinder_pressure', FluidPressure, qos_profile_sensor_data)
    log.register('/engine/crank_pressure_block', CrankPressureBlock, qos_profile_sensor_data)
    log.register('/skirt/state', SkirtState, QoSProfile(depth=10))
    for b in range(10):
        t = T0_NS + b * 10 * PERIOD_NS
        block = CrankPressureBlock(speed_rpm=1000.0,
                                   stamp_ns=[t + k * PERIOD_NS for k in range(10)],
                                   crank_angle_deg=[float(10 * b + k) for k in range(10)],
                                   cylinder_pressure_pa=[1e5 + 10 * b + k for k in range(10)])
        block.header.stamp.sec, block.header.stamp.nanosec = divmod(t + 9 * PERIOD_NS, 10**9)
        log.write('/engine/crank_pressure_block', block, t + 9 * PERIOD_NS)
        log.write('/skirt/state', SkirtState(crank_angle_deg=float(b)), t + 9 * PERIOD_NS + 1)
    log.close()
    return path


def test_the_default_topics_are_the_inputs_the_log_has_messages_on(log_path, block_log_path,
                                                                   tmp_path, capsys):
    parser = argparse.ArgumentParser()
    replay_cli.add_arguments(parser)
    args = parser.parse_args([str(log_path)])
    replay_cli.check_arguments(args)
    assert args.topics == ['/engine/crank_angle', '/engine/cylinder_pressure']
    args = parser.parse_args([str(block_log_path)])
    replay_cli.check_arguments(args)
    assert args.topics == ['/engine/crank_pressure_block']
    outputs = tmp_path / 'outputs.mcap'
    log = McapLogger(outputs)
    log.register('/skirt/state', SkirtState, QoSProfile(depth=10))
    log.write('/skirt/state', SkirtState(), T0_NS)
    log.close()
    assert replay_cli.run(parser.parse_args([str(outputs)])) == 2
    err = capsys.readouterr().err
    assert 'no messages on the engine inputs' in err and "recorded: ['/skirt/state']" in err


def test_a_log_of_blocks_replays_its_blocks(block_log_path, recorder):
    child = replay(block_log_path, '--rate', '4')
    out, err = child.communicate(timeout=60)
    assert child.returncode == 0, err
    want = [m.data for m in read_messages(block_log_path, ['/engine/crank_pressure_block'])]
    got = by_topic(recorder.snapshot())
    assert list(got) == ['/engine/crank_pressure_block']
    assert [d for d, _ in got['/engine/crank_pressure_block']] == want


def test_missing_or_foreign_file_is_a_clear_error(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    replay_cli.add_arguments(parser)
    assert replay_cli.run(parser.parse_args([str(tmp_path / 'none.mcap')])) == 2
    assert 'no such file' in capsys.readouterr().err
    (tmp_path / 'text.mcap').write_text('not an mcap file')
    assert replay_cli.run(parser.parse_args([str(tmp_path / 'text.mcap')])) == 2
    assert 'not an MCAP file' in capsys.readouterr().err


def test_replays_a_rosbag2_directory(tmp_path, recorder):
    """A bag directory written by rosbags (as `ros2 bag record -s mcap` lays it out)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    fluid = store.types['sensor_msgs/msg/FluidPressure']
    header = store.types['std_msgs/msg/Header']
    time_msg = store.types['builtin_interfaces/msg/Time']
    bag = tmp_path / 'bag'
    sent = []
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/engine/cylinder_pressure', fluid.__msgtype__,
                                     typestore=store)
        for i in range(20):
            data = store.serialize_cdr(fluid(header(time_msg(sec=1, nanosec=i), 'c'), 1e5 + i,
                                             0.0), fluid.__msgtype__)
            writer.write(conn, 10**9 + i * PERIOD_NS, data)
            sent.append(bytes(data))
    child = replay(bag, '--rate', '4', '--topics', '/engine/cylinder_pressure')
    out, err = child.communicate(timeout=60)
    assert child.returncode == 0, err
    assert [d for t, d, _ in recorder.snapshot() if t == '/engine/cylinder_pressure'] == sent


def test_replay_into_the_node_reproduces_the_offline_run(tmp_path, ros_context):
    """Inputs replayed into skirt_node give the states of the same inputs run offline."""
    pytest.importorskip('skirt_ros.skirt_node', reason='skirt_node not written yet')
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    from skirt_ros.core.sinks import MemorySink
    from skirt_ros.io import messages, offline
    from skirt_ros.io.config_file import load_sim_config

    overrides = ['grid.n_axial=10', 'grid.n_circumferential=6']
    config = load_sim_config(overrides=overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    inputs = tmp_path / 'inputs.mcap'
    log = McapLogger(inputs)
    log.register(offline.CRANK_TOPIC, CrankAngle, qos_profile_sensor_data)
    log.register(offline.PRESSURE_TOPIC, FluidPressure, qos_profile_sensor_data)
    for k, deg in enumerate(range(620, 746)):        # through the 720 deg wrap, 1 deg, 1000 rpm
        t = T0_NS + round(k * 1e9 / 6000.0)
        crank = CrankAngle(angle_deg=float(deg % 720), speed_rpm=1000.0, cycle=deg // 720)
        crank.header.stamp = messages.time_from_ns(t)
        pressure = FluidPressure(fluid_pressure=model.pressure_pa(deg % 720))
        pressure.header.stamp = messages.time_from_ns(t)
        log.write(offline.CRANK_TOPIC, crank, t)
        log.write(offline.PRESSURE_TOPIC, pressure, t + 1)
    log.close()
    memory = MemorySink()
    offline.run_offline(Simulation.from_config(config), inputs, sinks=[memory])
    expected = [result for _, result in memory.steps]

    node = subprocess.Popen(
        [sys.executable, '-c', 'from skirt_ros.skirt_node import main; main()',
         '--ros-args', '-p', 'grid.n_axial:=10', '-p', 'grid.n_circumferential:=6'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    listener = rclpy.create_node('replay_state_listener', context=ros_context)
    states = []
    state_sub = listener.create_subscription(SkirtState, '/skirt/state', states.append,
                                             QoSProfile(depth=1000))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(listener)
    try:
        # The node's state writer must reach this reader before the first step, or that
        # state is lost (CI, session 12: 25 of 26); the replay waits for the node's inputs.
        deadline = time.monotonic() + 30
        while not (state_sub.get_publisher_count()
                   and listener.count_subscribers(offline.CRANK_TOPIC)):
            assert time.monotonic() < deadline and node.poll() is None
            executor.spin_once(timeout_sec=0.05)
        # 125 deg at 1000 rpm is 21 ms; at --rate 0.02 it takes 1 s, one step per 42 ms.
        player = replay(inputs, '--rate', '0.02')
        deadline = time.monotonic() + 60
        while len(states) < len(expected) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert player.wait(timeout=60) == 0
    finally:
        node.send_signal(signal.SIGINT)
        try:
            node.communicate(timeout=30)
        finally:
            node.kill()
        executor.shutdown()
        listener.destroy_node()
    got_angles = [(m.cycle, m.crank_angle_deg) for m in states]
    missing = [(r.cycle, r.crank_angle_deg) for r in expected
               if (r.cycle, r.crank_angle_deg) not in got_angles]
    assert len(states) == len(expected), f'missing states (cycle, deg): {missing}'
    for msg, result in zip(states, expected):
        got = messages.state_msg_to_dict(msg)
        want = messages.state_msg_to_dict(messages.step_to_state_msg(result, msg.header.stamp))
        got.pop('solver_time_s'), want.pop('solver_time_s')
        assert got == want, result.crank_angle_deg
