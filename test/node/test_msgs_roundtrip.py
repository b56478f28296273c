"""
Every skirt_msgs type, and sensor_msgs/FluidPressure, crosses real rclpy unchanged.

Run as a script (``python test_msgs_roundtrip.py echo``) this file is the echo
node of the two-process test: it republishes each topic on <topic>_echo.
"""

import subprocess
import sys
import time

import numpy as np
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle
from skirt_msgs.msg import CycleSummary as CycleSummaryMsg
from skirt_msgs.msg import FilmField
from skirt_msgs.msg import SkirtState

from skirt_ros.core.results import CycleSummary
from skirt_ros.core.results import FIELD_ARRAY_NAMES
from skirt_ros.core.results import STATE_SCALAR_NAMES
from skirt_ros.core.results import StepResult
from skirt_ros.io import messages

TOPICS = {
    'roundtrip/crank_angle': CrankAngle,
    'roundtrip/cylinder_pressure': FluidPressure,
    'roundtrip/skirt_state': SkirtState,
    'roundtrip/film_field': FilmField,
    'roundtrip/cycle_summary': CycleSummaryMsg,
}
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
N_AXIAL, N_CIRC = 30, 40
ECHO_LIFETIME_S = 60.0


def sample_messages():
    """Return one message per topic, every field set to a distinct non-default value."""
    rng = np.random.default_rng(3)
    stamp = messages.time_from_ns(1_765_000_000_123_456_789)
    scalars = {name: 1.5 + 0.75 * i for i, name in enumerate(STATE_SCALAR_NAMES)}
    scalars.update(cycle=17, solver_iterations=23, converged=False)
    step = StepResult(
        **scalars,
        axial_position_m=np.linspace(0.0, 0.0338, N_AXIAL),
        theta_rad=rng.uniform(-0.65, 3.8, N_CIRC),
        **{name: rng.normal(size=(N_AXIAL, N_CIRC)) * 1e-5 for name in FIELD_ARRAY_NAMES})
    summary = CycleSummary(cycle=17, speed_rpm=1500.0, fmep_pa=18_250.0, friction_work_j=2.75,
                           mean_power_loss_w=41.0, min_moft_m=8.5e-7,
                           min_moft_crank_angle_deg=372.5, max_hydrodynamic_pressure_pa=3.1e6,
                           max_contact_pressure_pa=2.2e7, periodic_residual=4.0e-4,
                           periodic=True)
    crank = CrankAngle(angle_deg=372.5, speed_rpm=1500.0, cycle=17)
    crank.header.stamp, crank.header.frame_id = stamp, 'crank'
    pressure = FluidPressure(fluid_pressure=4.75e6, variance=2.5e3)
    pressure.header.stamp, pressure.header.frame_id = stamp, 'cylinder'
    return {
        'roundtrip/crank_angle': crank,
        'roundtrip/cylinder_pressure': pressure,
        'roundtrip/skirt_state': messages.step_to_state_msg(step, stamp, 'skirt'),
        'roundtrip/film_field': messages.step_to_film_msg(step, stamp, 'skirt'),
        'roundtrip/cycle_summary': messages.cycle_to_msg(summary, stamp, 'skirt'),
    }


def spin_until(executor, done, timeout_s, tick=None):
    """Spin until done() is true; call tick() every 0.25 s; return False on timeout."""
    end = time.monotonic() + timeout_s
    next_tick = time.monotonic()
    while not done():
        if time.monotonic() > end:
            return False
        if tick is not None and time.monotonic() >= next_tick:
            tick()
            next_tick = time.monotonic() + 0.25
        executor.spin_once(timeout_sec=0.02)
    return True


def exchange(executor, sender, receiver, echo_suffix, timeout_s):
    """Publish each sample from sender until receiver gets it back; return sent, received."""
    sent = sample_messages()
    received = {}
    pubs = {t: sender.create_publisher(TOPICS[t], t, QOS) for t in TOPICS}
    for topic, msg_type in TOPICS.items():
        receiver.create_subscription(
            msg_type, topic + echo_suffix,
            lambda msg, topic=topic: received.setdefault(topic, msg), QOS)

    def publish_missing():
        for topic, pub in pubs.items():
            if topic not in received and pub.get_subscription_count() > 0:
                pub.publish(sent[topic])

    ok = spin_until(executor, lambda: len(received) == len(TOPICS), timeout_s, publish_missing)
    assert ok, f'no message back within {timeout_s} s on: {sorted(set(TOPICS) - set(received))}'
    return sent, received


def assert_received_equals_sent(sent, received):
    for topic in TOPICS:
        assert type(received[topic]) is type(sent[topic])
        assert received[topic] == sent[topic], f'{topic} changed on the way'
    film_sent = messages.film_msg_to_arrays(sent['roundtrip/film_field'])
    film_back = messages.film_msg_to_arrays(received['roundtrip/film_field'])
    assert film_back['film_thickness_m'].shape == (N_AXIAL, N_CIRC)
    for name, values in film_sent.items():
        np.testing.assert_array_equal(film_back[name], values, err_msg=name)
    state = messages.state_msg_to_dict(received['roundtrip/skirt_state'])
    assert state == messages.state_msg_to_dict(sent['roundtrip/skirt_state'])
    assert (state['cycle'], state['solver_iterations'], state['converged']) == (17, 23, False)
    assert received['roundtrip/cylinder_pressure'].fluid_pressure == 4.75e6
    assert messages.time_to_ns(received['roundtrip/crank_angle'].header.stamp) == \
        1_765_000_000_123_456_789
    assert messages.cycle_msg_to_summary(received['roundtrip/cycle_summary']).fmep_pa == 18_250.0


def test_every_type_round_trips_between_two_nodes_in_one_process(ros_context):
    executor = SingleThreadedExecutor(context=ros_context)
    sender = Node('roundtrip_sender', context=ros_context)
    receiver = Node('roundtrip_receiver', context=ros_context)
    executor.add_node(sender)
    executor.add_node(receiver)
    try:
        sent, received = exchange(executor, sender, receiver, '', timeout_s=15.0)
        assert_received_equals_sent(sent, received)
    finally:
        executor.shutdown()
        sender.destroy_node()
        receiver.destroy_node()


def test_every_type_round_trips_through_an_echo_node_in_another_process(ros_context):
    echo = subprocess.Popen([sys.executable, __file__, 'echo'], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    executor = SingleThreadedExecutor(context=ros_context)
    node = Node('roundtrip_client', context=ros_context)
    executor.add_node(node)
    try:
        sent, received = exchange(executor, node, node, '_echo', timeout_s=30.0)
        assert_received_equals_sent(sent, received)
    finally:
        executor.shutdown()
        node.destroy_node()
        echo.terminate()
        try:
            output, _ = echo.communicate(timeout=10.0)
        except subprocess.TimeoutExpired:
            echo.kill()
            output, _ = echo.communicate()
    assert echo.returncode in (0, -15), f'echo node failed ({echo.returncode}):\n{output}'


def run_echo_node():
    """Republish every TOPICS message on <topic>_echo until terminated (or 60 s pass)."""
    import rclpy

    rclpy.init()
    node = Node('roundtrip_echo')
    for topic, msg_type in TOPICS.items():
        pub = node.create_publisher(msg_type, topic + '_echo', QOS)
        node.create_subscription(msg_type, topic, lambda msg, pub=pub: pub.publish(msg), QOS)
    end = time.monotonic() + ECHO_LIFETIME_S
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # SIGTERM from the test: rclpy shuts the context down
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    if sys.argv[1:] != ['echo']:
        sys.exit('usage: test_msgs_roundtrip.py echo')
    run_echo_node()
