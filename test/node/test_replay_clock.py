"""
`skirt replay` drives /clock, and skirt_node run with use_sim_time follows it.

Proves, with real processes: /clock carries log times only (each within the log's
span, never backwards, the last one the log's last input); the node's
/diagnostics are stamped with that clock (a log from 2001, not today) and its
skirt/state keeps the recorded header stamps; --clock 0 publishes no clock.
"""

import argparse
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, SkirtState

from skirt_ros import node_status, topics
from skirt_ros.cli import replay as replay_cli
from skirt_ros.io import offline
from skirt_ros.io.mcap_log import McapLogger
from skirt_ros.io.messages import time_from_ns, time_to_ns
from skirt_ros.processes import stop_process as stop

T0_NS = 1_000_000_000 * 10**9       # 2001-09-09: far from the wall clock of any test run
NS_PER_DEG = 1e9 / 6000.0           # 1000 rpm
N_SAMPLES = 721                     # one cycle at 1 deg and the closing sample
LOG_OFFSET_NS = 1_000_000           # logged (received) 1 ms after the stamp
SKIRT_REPLAY = (sys.executable, '-m', 'skirt_ros.cli.main', 'replay')


@pytest.fixture(scope='module')
def log_path(tmp_path_factory):
    path = tmp_path_factory.mktemp('clock') / 'inputs.mcap'
    log = McapLogger(path)
    log.register(offline.CRANK_TOPIC, CrankAngle, qos_profile_sensor_data)
    log.register(offline.PRESSURE_TOPIC, FluidPressure, qos_profile_sensor_data)
    for k in range(N_SAMPLES):
        stamp = T0_NS + round(k * NS_PER_DEG)
        crank = CrankAngle(angle_deg=float(k % 720), speed_rpm=1000.0, cycle=k // 720)
        crank.header.stamp = time_from_ns(stamp)
        pressure = FluidPressure(fluid_pressure=1e5 + 1e3 * (k % 720))
        pressure.header.stamp = time_from_ns(stamp)
        log.write(offline.CRANK_TOPIC, crank, stamp + LOG_OFFSET_NS)
        log.write(offline.PRESSURE_TOPIC, pressure, stamp + LOG_OFFSET_NS + 1)
    log.close()
    return path


def test_clock_option_is_validated(log_path):
    parser = argparse.ArgumentParser()
    replay_cli.add_arguments(parser)
    args = parser.parse_args([str(log_path), '--clock', '-1'])
    with pytest.raises(ValueError, match='--clock -1.0: must be 0'):
        replay_cli.check_arguments(args)
    args = parser.parse_args([str(log_path), '--wait-for-node', '-1'])
    with pytest.raises(ValueError, match='--wait-for-node -1.0: must be >= 0'):
        replay_cli.check_arguments(args)


def listen(context, got):
    import rclpy
    node = rclpy.create_node('clock_listener', context=context)
    node.create_subscription(Clock, topics.CLOCK, got['clock'].append, QoSProfile(depth=5000))
    state_sub = node.create_subscription(SkirtState, topics.absolute(topics.STATE),
                                         got['state'].append, QoSProfile(depth=1000))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got['diag'].append, 100)
    node.create_subscription(DiagnosticStatus, node_status.STATUS_TOPIC, got['status'].append,
                             node_status.STATUS_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    return node, executor, state_sub


def test_replay_drives_the_clock_and_the_node_follows_it(log_path, ros_context):
    got = {'clock': [], 'state': [], 'diag': [], 'status': []}
    listener, executor, state_sub = listen(ros_context, got)
    solver = subprocess.Popen(
        [sys.executable, '-m', 'skirt_ros.skirt_node', '--ros-args',
         '-p', 'use_sim_time:=true', '-p', 'grid.n_axial:=8', '-p', 'grid.n_circumferential:=4',
         '-p', 'diagnostics_period_s:=0.005'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # The node's outputs reach the listener: its state writer is matched on our side,
        # and its status (announced with it; /diagnostics waits for the clock) arrives.
        deadline = time.monotonic() + 60
        while not (got['status'] and state_sub.get_publisher_count()):
            assert time.monotonic() < deadline and solver.poll() is None
            time.sleep(0.05)
        # 120 ms of log at --rate 0.05: 2.4 s of wall time, so the 100 Hz clock ticks often.
        # The replay starts once the node's status says it hears both inputs, then waits
        # --delay for the listener's /clock reader (it waits for no clock subscriber).
        player = subprocess.run([*SKIRT_REPLAY, str(log_path), '--rate', '0.05', '--delay', '1'],
                                capture_output=True, text=True, timeout=60)
        assert player.returncode == 0, player.stderr
        assert 'skirt_solver hears every replayed input' in player.stderr
        deadline = time.monotonic() + 30
        while len(got['state']) < 145 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        stop(solver)
        executor.shutdown()
        listener.destroy_node()
    first_log = T0_NS + LOG_OFFSET_NS
    last_log = T0_NS + round((N_SAMPLES - 1) * NS_PER_DEG) + LOG_OFFSET_NS + 1
    clock = [time_to_ns(c.clock) for c in got['clock']]
    assert len(clock) > 50
    assert all(first_log <= t <= last_log for t in clock)
    assert clock == sorted(clock) and clock[-1] == last_log
    # The node's timers and stamps run on the replayed clock, not the wall clock.
    # (0 before the first /clock arrives: ROS time starts at zero under use_sim_time.)
    diag_stamps = [time_to_ns(d.header.stamp) for d in got['diag']]
    in_log = [t for t in diag_stamps if first_log <= t <= last_log]
    assert len(in_log) > 10 and set(diag_stamps) - set(in_log) <= {0}
    # Every step, at the recorded stamps (a lost crank sample would move one by 1 ns;
    # the last /diagnostics comes before the last inputs: the clock stops at the log's end).
    want = [T0_NS + round(k * 5 * NS_PER_DEG) for k in range(145)]
    stamps = [time_to_ns(s.header.stamp) for s in got['state']]
    assert stamps == want, [(t - T0_NS) / (5 * NS_PER_DEG) for t in set(want) - set(stamps)]


def test_clock_zero_publishes_no_clock(log_path, ros_context):
    got = {'clock': [], 'state': [], 'diag': [], 'status': []}
    listener, executor, _ = listen(ros_context, got)
    crank = []
    listener.create_subscription(CrankAngle, offline.CRANK_TOPIC, crank.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        player = subprocess.run([*SKIRT_REPLAY, str(log_path), '--clock', '0',
                                 '--rate', '0.5', '--delay', '1.0'],
                                capture_output=True, text=True, timeout=60)
        assert player.returncode == 0, player.stderr
        time.sleep(0.3)
    finally:
        executor.shutdown()
        listener.destroy_node()
    assert len(crank) > 600     # the listener was connected to the replay all along
    assert got['clock'] == []
