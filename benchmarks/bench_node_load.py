"""
Input load of skirt_node: highest crank/pressure rate received without loss while solving.

Starts skirt_node (solver in its worker thread, busy the whole time because the inputs
outrun it) and, for each rate factor, a virtual_engine at 1 deg resolution and
1000 rpm (rate factor 1 = 6 kHz per topic) for a few cycles. The node's /diagnostics
counters give the samples received; a trial is loss-free when they equal the samples
published on both topics. Prints JSON with the command that produced it.
Usage: python benchmarks/bench_node_load.py [--cycles 10] [--rate-factors 0.5 1 2 4]
       [--set grid.n_axial=12 ...]
"""

import argparse
import json
import os
from pathlib import Path
import platform
import re
import shlex
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor

from skirt_ros.cli.demo import lock_free_domain_id

REPO = Path(__file__).resolve().parents[1]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
DESIGN_RATE_HZ = 6000.0  # 1 deg at 1000 rpm


def ros_cmd(module, params):
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file', CONFIG]
    for p in params:
        cmd += ['-p', p]
    return cmd


class DiagnosticsProbe:
    """Keeps the node's latest /diagnostics key/values."""

    def __init__(self, context):
        self.node = rclpy.create_node('bench_node_load', context=context)
        self.latest = {}
        self.count = 0
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self):
        self.executor.shutdown()
        self.thread.join(5.0)
        self.node.destroy_node()

    def _on_diag(self, msg):
        values = {}
        for status in msg.status:
            values.update({kv.key: kv.value for kv in status.values})
        self.latest = values
        self.count += 1

    def settled(self, timeout_s=15.0):
        """Counters once two consecutive reports agree on the samples received."""
        end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < end:
            n = self.count
            while self.count == n and time.monotonic() < end:
                time.sleep(0.05)
            now = (self.latest.get('crank_angle_received'),
                   self.latest.get('cylinder_pressure_received'))
            if now == last:
                return dict(self.latest)
            last = now
        return dict(self.latest)


def received(values):
    return int(values['crank_angle_received']), int(values['cylinder_pressure_received'])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cycles', type=int, default=10)
    parser.add_argument('--rate-factors', type=float, nargs='+', default=[0.5, 1.0, 2.0, 4.0])
    parser.add_argument('--set', action='append', default=['grid.n_axial=12',
                                                           'grid.n_circumferential=8'])
    args = parser.parse_args(argv)
    domain_id, lock = lock_free_domain_id()
    os.environ.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    probe = DiagnosticsProbe(context)
    node_params = [s.replace('=', ':=', 1) for s in args.set] + [
        'input_queue_size:=20000', 'max_angle_jump_deg:=90.0']
    node = subprocess.Popen(ros_cmd('skirt_ros.skirt_node', node_params),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    trials = []
    try:
        before = probe.settled(30.0)
        base = received(before) if before else (0, 0)
        for factor in args.rate_factors:
            engine = subprocess.run(
                ros_cmd('skirt_ros.virtual_engine', [
                    f'cycles:={args.cycles}', f'rate_factor:={factor}',
                    'resolution_deg:=1.0', 'engine.speed_rpm:=1000.0',
                    'wait_for_subscribers:=1']),
                capture_output=True, text=True, timeout=600)
            text = engine.stdout + engine.stderr
            match = re.search(r'published (\d+) samples in ([\d.]+) s', text)
            if engine.returncode != 0 or match is None:
                raise RuntimeError(f'virtual_engine failed: {text[-500:]}')
            published, wall_s = int(match.group(1)), float(match.group(2))
            values = probe.settled()
            now = received(values)
            got = (now[0] - base[0], now[1] - base[1])
            base = now
            trials.append({
                'rate_factor': factor, 'target_rate_hz_per_topic': DESIGN_RATE_HZ * factor,
                'achieved_rate_hz_per_topic': published / wall_s, 'published': published,
                'crank_angle_received': got[0], 'cylinder_pressure_received': got[1],
                'loss_free': got == (published, published),
                'steps_solved_total': int(values['steps_solved']),
                'steps_dropped_total': int(values['steps_dropped']),
                'last_solver_time_s': float(values['last_solver_time_s']),
            })
            print(json.dumps(trials[-1]), file=sys.stderr, flush=True)
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(20)
        probe.close()
        context.try_shutdown()
        lock.close()
    free = [t['achieved_rate_hz_per_topic'] for t in trials if t['loss_free']]
    report = {
        'command': shlex.join([sys.executable] + sys.argv),
        'machine': f'{platform.machine()} {os.cpu_count()} cores, '
                   f'load {os.getloadavg()[0]:.1f}',
        'worker': 'thread',
        'design_rate_hz_per_topic': DESIGN_RATE_HZ,
        'highest_loss_free_rate_hz_per_topic': max(free) if free else 0.0,
        # The virtual engine paces itself to within 1 % (start-up and the closing sample
        # count in the elapsed time): a trial at >= 99 % of 6 kHz with no loss counts.
        'design_load_loss_free': any(
            t['loss_free'] and t['achieved_rate_hz_per_topic'] >= 0.99 * DESIGN_RATE_HZ
            for t in trials),
        'trials': trials,
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
