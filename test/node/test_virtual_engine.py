"""virtual_engine: samples, stamps, pressures, pacing and exit, through real rclpy."""

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock

from skirt_ros import node_status
from skirt_ros.core.config import EngineConfig, PressureModelConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.io.config_file import load_params
from skirt_ros.io.messages import time_to_ns
from skirt_ros.virtual_engine import EngineSchedule, pressure_source, VirtualEngine

REPO = Path(__file__).resolve().parents[2]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
# best effort, like the sensor-data profile, but deep enough for bursts of samples
INPUT_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)


def engine_cmd(*params):
    """Command line of virtual_engine with the packaged params file and -p overrides."""
    cmd = [sys.executable, '-m', 'skirt_ros.virtual_engine', '--ros-args',
           '--params-file', CONFIG]
    for p in params:
        cmd += ['-p', p]
    return cmd


def model_configs():
    flat = load_params(CONFIG, 'virtual_engine')
    return EngineConfig.from_flat(flat), PressureModelConfig.from_flat(flat)


class Recorder:
    """
    A test node that records /engine/* with their receive times.

    It stands in for skirt_solver in the startup handshake (node_status.py): it
    publishes the status each time its readers match a publisher, so an engine run
    with wait_for_node starts only once these readers hear it. Waiting for the
    engine's own subscription count instead loses the first samples whenever the
    reader matches later than the writer does.
    """

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('engine_recorder', context=context)
        self.crank, self.pressure, self.blocks = [], [], []
        events = SubscriptionEventCallbacks(matched=lambda info: self._publish_status())
        self.status_pub = self.node.create_publisher(
            DiagnosticStatus, node_status.STATUS_TOPIC, node_status.STATUS_QOS)
        self.subs = [
            self.node.create_subscription(
                CrankAngle, '/engine/crank_angle',
                lambda m: self.crank.append((time.monotonic(), m)), INPUT_QOS,
                event_callbacks=events),
            self.node.create_subscription(
                FluidPressure, '/engine/cylinder_pressure',
                lambda m: self.pressure.append((time.monotonic(), m)), INPUT_QOS,
                event_callbacks=events),
            self.node.create_subscription(
                CrankPressureBlock, '/engine/crank_pressure_block',
                lambda m: self.blocks.append((time.monotonic(), m)), INPUT_QOS,
                event_callbacks=events)]
        self._publish_status()
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _publish_status(self):
        matched = {sub.topic_name: sub.get_publisher_count() for sub in self.subs}
        self.status_pub.publish(node_status.status_msg(node_status.READY, matched))

    def wait_for(self, samples, n, timeout_s=10.0):
        """Wait until the list samples holds n messages (those in flight after the run)."""
        end = time.monotonic() + timeout_s
        while len(samples) < n and time.monotonic() < end:
            time.sleep(0.01)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def recorder(ros_context):
    rec = Recorder(ros_context)
    yield rec
    rec.close()


def run_engine(*params, timeout_s=30.0):
    proc = subprocess.run(engine_cmd(*params), env=os.environ.copy(), capture_output=True,
                          text=True, timeout=timeout_s)
    return proc


def test_one_cycle_at_1_deg_all_samples_right_and_paced(recorder):
    rate_factor = 0.1  # 600 samples/s per topic; one cycle takes 1.2 s of wall time
    proc = run_engine('cycles:=1', f'rate_factor:={rate_factor}', 'wait_for_node:=true')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'published 721 samples' in proc.stdout + proc.stderr
    recorder.wait_for(recorder.crank, 721)
    recorder.wait_for(recorder.pressure, 721)
    crank = [m for _, m in recorder.crank]
    pressure = [m for _, m in recorder.pressure]
    assert len(crank) == len(pressure) == 721  # no loss at this rate
    angles = np.array([m.angle_deg for m in crank])
    np.testing.assert_array_equal(angles, np.r_[np.arange(720.0), 0.0])
    assert [m.cycle for m in crank] == [0] * 720 + [1]
    assert {m.speed_rpm for m in crank} == {1000.0}
    stamps = np.array([time_to_ns(m.header.stamp) for m in crank])
    # stamps are engine time: 1 deg at 1000 rpm = 166666.67 ns, whatever the rate factor
    np.testing.assert_allclose(stamps - stamps[0], np.arange(721) * 1e9 / 6000.0, atol=1.0)
    assert [time_to_ns(m.header.stamp) for m in pressure] == list(stamps)
    engine_cfg, model_cfg = model_configs()
    model = CylinderPressureModel(engine_cfg, model_cfg)
    np.testing.assert_allclose([m.fluid_pressure for m in pressure], model.pressure_pa(angles),
                               rtol=1e-12)
    # paced: 720 deg at 1000 rpm is 0.12 s of engine time, 1.2 s of wall time at 0.1.
    # The engine catches up after a stall (it keeps to its schedule), so a loaded machine
    # shortens the span; unpaced, the cycle would take about 0.05 s.
    wall_span = recorder.crank[-1][0] - recorder.crank[0][0]
    assert wall_span >= 0.5 * 0.12 / rate_factor


def test_blocks_carry_the_samples_of_the_per_sample_topics(recorder):
    proc = run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_node:=true',
                      'block_samples:=100')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'published 721 samples' in proc.stdout + proc.stderr
    recorder.wait_for(recorder.blocks, 8)
    blocks = [m for _, m in recorder.blocks]
    assert recorder.crank == [] and recorder.pressure == []  # blocks instead, not as well
    assert [len(b.stamp_ns) for b in blocks] == [100] * 7 + [21]
    assert all(len(b.crank_angle_deg) == len(b.cylinder_pressure_pa) == len(b.stamp_ns)
               for b in blocks)
    angles = np.concatenate([b.crank_angle_deg for b in blocks])
    np.testing.assert_array_equal(angles, np.r_[np.arange(720.0), 0.0])
    stamps = np.concatenate([b.stamp_ns for b in blocks])
    np.testing.assert_allclose(stamps - stamps[0], np.arange(721) * 1e9 / 6000.0, atol=1.0)
    assert [time_to_ns(b.header.stamp) for b in blocks] == [int(b.stamp_ns[-1]) for b in blocks]
    assert {b.speed_rpm for b in blocks} == {1000.0}
    model = CylinderPressureModel(*model_configs())
    np.testing.assert_allclose(np.concatenate([b.cylinder_pressure_pa for b in blocks]),
                               model.pressure_pa(angles), rtol=1e-12)


@pytest.mark.parametrize('rate_factor, period_s, tick_s', [
    (1.0, 0.001, 72 / 6000.0),      # a block of 72 samples at 1000 rpm lasts 12 ms
    (4.0, 0.001, 72 / 6000.0 / 4),  # faster than real time: a quarter of the wall time
    (1.0, 0.05, 0.05),              # a publish_period_s longer than a block is kept
])
def test_blocks_tick_once_a_block_and_publish_every_sample(ros_context, rate_factor,
                                                           period_s, tick_s):
    argv = ['virtual_engine', '--ros-args', '-p', 'block_samples:=72', '-p', 'cycles:=1',
            '-p', f'rate_factor:={rate_factor}', '-p', f'publish_period_s:={period_s}',
            '-p', 'engine.speed_rpm:=1000.0', '-p', 'resolution_deg:=1.0']
    engine = VirtualEngine(argv, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(engine)
    try:
        assert engine._timer.timer_period_ns == round(period_s * 1e9)  # until it starts
        end = time.monotonic() + 10.0
        while not engine.done and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        assert engine._timer.timer_period_ns == round(tick_s * 1e9)
        assert engine.done and engine.published == 721
    finally:
        executor.shutdown()
        engine.destroy_node()


def test_start_mid_cycle_and_resolution(recorder):
    proc = run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_node:=true',
                      'start_angle_deg:=500.0', 'resolution_deg:=5.0')
    assert proc.returncode == 0, proc.stderr
    recorder.wait_for(recorder.crank, 145)
    crank = [m for _, m in recorder.crank]
    assert len(crank) == 145
    assert crank[0].angle_deg == 500.0 and crank[44].angle_deg == 0.0
    assert [m.cycle for m in crank[:44]] == [0] * 44 and crank[44].cycle == 1
    assert crank[-1].angle_deg == 500.0


def test_bad_parameter_exits_with_a_clear_error():
    proc = run_engine('resolution_deg:=-1.0', timeout_s=20.0)
    assert proc.returncode == 2
    assert 'resolution_deg' in proc.stdout + proc.stderr
    assert 'out of range' in proc.stdout + proc.stderr


def test_cycle_variation_is_seeded_and_changes_the_peak():
    engine_cfg, model_cfg = model_configs()

    def peaks(seed):
        sched = EngineSchedule(1000.0, 1.0, 0.0, 5,
                               pressure_source(engine_cfg, model_cfg, variation=0.05, seed=seed))
        p = np.array([sched.sample(k)[3] for k in range(5 * 720)]).reshape(5, 720)
        return p.max(axis=1)

    a, b, c = peaks(1), peaks(1), peaks(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a) / np.mean(a) > 0.005  # the peaks do vary from cycle to cycle


def test_csv_trace_is_published_interpolated(tmp_path):
    path = tmp_path / 'trace.csv'
    path.write_text('crank_angle_deg,pressure_pa\n0,1e5\n360,4e6\n719,1e5\n')
    engine_cfg, model_cfg = model_configs()
    sched = EngineSchedule(1000.0, 90.0, 0.0, 1,
                           pressure_source(engine_cfg, model_cfg, trace_path=str(path)))
    p = [sched.sample(k)[3] for k in range(sched.n_samples)]
    np.testing.assert_allclose(p[:5], [1e5, 1e5 + 3.9e6 / 4, 1e5 + 3.9e6 / 2,
                                       1e5 + 3.9e6 * 3 / 4, 4e6])
    with pytest.raises(ValueError, match='cycle_variation'):
        pressure_source(engine_cfg, model_cfg, trace_path=str(path), variation=0.1)
