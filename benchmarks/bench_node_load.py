"""
Input load of skirt_node: inputs received against sent, steps solved against expected.

Starts skirt_node (rigid skirt unless --set says otherwise) and, for each rate
factor, a virtual_engine at 1 deg resolution and --rpm (1000 rpm at rate factor 1 =
6 kHz per topic) for --cycles cycles, on the per-sample topics or, with
--block-samples N, as CrankPressureBlock messages of N samples. The node's
/diagnostics counters give the samples received and the steps solved; a trial is
loss-free when every sample published arrived, and complete when every 5 deg step
of them was solved. --soak-s S runs one trial of S seconds at rate factor 1 and
samples the node's memory (VmRSS) every 10 s; Ctrl-C ends it early with the
figures so far ("interrupted": true). CPU shares of the node, its solver
process and the engine come from /proc, and the solver process's CPU per solved
step (counted until the queue has drained). Prints JSON with the command that produced it.
Usage: python benchmarks/bench_node_load.py [--cycles 10] [--rate-factors 0.5 1 2 4]
       [--rpm 1000] [--block-samples 72] [--soak-s 600] [--set grid.n_axial=12 ...]
"""

import argparse
import json
import math
import os
from pathlib import Path
import platform
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy

from skirt_ros.cli.demo import lock_free_domain_id
from skirt_ros.spun_node import SpunNode

REPO = Path(__file__).resolve().parents[1]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
STEP_DEG = 5.0
RESOLUTION_DEG = 1.0
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


def ros_cmd(module, params):
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file', CONFIG]
    for p in params:
        cmd += ['-p', p]
    return cmd


class DiagnosticsProbe(SpunNode):
    """Keeps the node's latest /diagnostics key/values."""

    def __init__(self, context):
        super().__init__(context, 'bench_node_load')
        self.latest = {}
        self.count = 0
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_diag(self, msg):
        values = {}
        for status in msg.status:
            values.update({kv.key: kv.value for kv in status.values})
        self.latest = values
        self.count += 1

    def settled(self, timeout_s=15.0):
        """Counters once two consecutive reports agree on samples received and steps solved."""
        end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < end:
            n = self.count
            self.wait(lambda: self.count != n, end - time.monotonic())
            now = tuple(self.latest.get(k) for k in (
                'crank_angle_received', 'cylinder_pressure_received', 'steps_solved',
                'steps_queued'))
            if now == last and now[-1] == '0':
                return dict(self.latest)
            last = now
        return dict(self.latest)


class ProcStat:
    """CPU seconds and resident memory of a process, from /proc."""

    def __init__(self, pid):
        self.pid = pid

    def cpu_s(self):
        try:
            fields = Path(f'/proc/{self.pid}/stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            return math.nan
        return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS

    def children(self):
        """ProcStats of the process's children (the node's solver process)."""
        kids = []
        for stat in Path('/proc').glob('[0-9]*/stat'):
            try:
                if int(stat.read_text().rsplit(')', 1)[1].split()[1]) == self.pid:
                    kids.append(ProcStat(int(stat.parent.name)))
            except (OSError, ValueError, IndexError):
                continue
        return kids

    def rss_mb(self):
        try:
            for line in Path(f'/proc/{self.pid}/status').read_text().splitlines():
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
        except OSError:
            pass
        return math.nan


def total_cpu_s(stats):
    """CPU seconds of several processes (ProcStats) together."""
    return sum(stat.cpu_s() for stat in stats)


COUNTERS = ('crank_angle_received', 'cylinder_pressure_received', 'steps_solved',
            'steps_dropped', 'cycles_skipped', 'resyncs', 'gaps_resumed', 'not_converged',
            'solver_errors')


def counters(values):
    return {k: int(values.get(k, 0)) for k in COUNTERS}


def run_trial(args, factor, probe, node_stat, base, cycles):
    """Run one virtual_engine to its end; return the trial's figures and the new base."""
    engine_params = [f'cycles:={cycles}', f'rate_factor:={factor}',
                     f'resolution_deg:={RESOLUTION_DEG}', f'engine.speed_rpm:={args.rpm}',
                     'wait_for_subscribers:=1', f'block_samples:={args.block_samples}']
    with tempfile.TemporaryFile('w+') as log:
        # Own sessions: a Ctrl-C at the terminal reaches this script only, which stops
        # the engine and still reads the node's counters.
        engine = subprocess.Popen(ros_cmd('skirt_ros.virtual_engine', engine_params),
                                  stdout=log, stderr=subprocess.STDOUT, text=True,
                                  start_new_session=True)
        engine_stat = ProcStat(engine.pid)
        solver_stats = node_stat.children()
        node_cpu0, t0 = node_stat.cpu_s(), time.monotonic()
        solver_cpu0 = total_cpu_s(solver_stats)
        engine_cpu = 0.0
        rss = []
        next_rss = t0
        next_progress = t0 + 60.0
        interrupted = False
        while engine.poll() is None:
            try:
                engine_cpu = max(engine_cpu, engine_stat.cpu_s())
                now = time.monotonic()
                if now >= next_rss:
                    rss.append(round(node_stat.rss_mb(), 1))
                    next_rss += 10.0
                if now >= next_progress:   # a line a minute: the figures of any shorter run
                    progress = {k: v - base[k] for k, v in counters(probe.latest).items()}
                    print(json.dumps({'elapsed_s': round(now - t0), **progress,
                                      'node_rss_mb': rss[-1],
                                      'load_average_1min': round(os.getloadavg()[0], 2)}),
                          file=sys.stderr, flush=True)
                    next_progress += 60.0
                time.sleep(0.2)
            except KeyboardInterrupt:   # Ctrl-C ends a soak early: the figures so far
                interrupted = True
                engine.send_signal(signal.SIGINT)
                engine.wait(20)
        wall_s = time.monotonic() - t0
        node_cpu = node_stat.cpu_s() - node_cpu0
        solver_cpu = total_cpu_s(solver_stats) - solver_cpu0
        log.seek(0)
        text = log.read()
    match = re.search(r'published (\d+) samples in ([\d.]+) s', text)
    if engine.returncode not in (0, -signal.SIGINT) or match is None:
        raise RuntimeError(f'virtual_engine failed: {text[-500:]}')
    published, engine_wall_s = int(match.group(1)), float(match.group(2))
    values = probe.settled(60.0)
    # The queue drains after the engine ends: CPU until then, per step solved in all.
    solver_cpu_settled = total_cpu_s(solver_stats) - solver_cpu0
    now = counters(values)
    got = {k: now[k] - base[k] for k in COUNTERS}
    rss.append(round(node_stat.rss_mb(), 1))
    expected_steps = math.floor((published - 1) * RESOLUTION_DEG / STEP_DEG) + 1
    trial = {
        'interrupted': interrupted,
        'rate_factor': factor, 'rpm': args.rpm, 'block_samples': args.block_samples,
        'target_rate_hz_per_topic': args.rpm * 6.0 / RESOLUTION_DEG * factor,
        'achieved_rate_hz_per_topic': published / engine_wall_s,
        'engine_time_s': (published - 1) * RESOLUTION_DEG / (6.0 * args.rpm),
        'published': published,
        'crank_angle_received': got['crank_angle_received'],
        'cylinder_pressure_received': got['cylinder_pressure_received'],
        # Stopped by Ctrl-C, the engine's count can miss the sample it was publishing.
        'loss_free': all(n == published or (interrupted and n == published + 1)
                         for n in (got['crank_angle_received'],
                                   got['cylinder_pressure_received'])),
        'steps_expected': expected_steps, 'steps_solved': got['steps_solved'],
        'every_step_solved': got['steps_solved'] == expected_steps,
        'steps_dropped': got['steps_dropped'], 'cycles_skipped': got['cycles_skipped'],
        'resyncs': got['resyncs'], 'gaps_resumed': got['gaps_resumed'],
        'not_converged': got['not_converged'], 'solver_errors': got['solver_errors'],
        'last_solver_time_s': float(values.get('last_solver_time_s', 'nan')),
        'node_cpu_percent': round(100.0 * node_cpu / wall_s, 1),
        'engine_cpu_percent': round(100.0 * engine_cpu / wall_s, 1),
        # The node's solver process (node parameter solver_process, the default).
        'solver_process_cpu_percent': round(100.0 * solver_cpu / wall_s, 1),
        'solver_process_cpu_ms_per_solved_step': round(
            1e3 * solver_cpu_settled / max(got['steps_solved'], 1), 3),
        'node_rss_mb': rss if len(rss) <= 8 else {
            'first': rss[0], 'after_60_s': rss[min(6, len(rss) - 1)], 'max': max(rss),
            'last': rss[-1], 'samples': len(rss)},
        'load_average_1min_after': round(os.getloadavg()[0], 2),
    }
    return trial, now


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cycles', type=int, default=10)
    parser.add_argument('--rate-factors', type=float, nargs='+', default=[0.5, 1.0, 2.0, 4.0])
    parser.add_argument('--rpm', type=float, default=1000.0)
    parser.add_argument('--block-samples', type=int, default=0,
                        help='publish CrankPressureBlock messages of this many samples')
    parser.add_argument('--soak-s', type=float, default=0.0,
                        help='one trial of this many seconds at rate factor 1')
    parser.add_argument('--set', action='append', default=['elastic.enabled=false'],
                        help='node parameter key=value (default: elastic.enabled=false)')
    args = parser.parse_args(argv)
    if args.soak_s < 0 or args.rpm <= 0 or args.cycles < 1 or args.block_samples < 0:
        parser.error('--soak-s >= 0, --rpm > 0, --cycles >= 1, --block-samples >= 0')
    domain_id, lock = lock_free_domain_id()
    os.environ.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    probe = DiagnosticsProbe(context)
    node_params = [s.replace('=', ':=', 1) for s in args.set] + [
        'input_queue_size:=20000', 'max_angle_jump_deg:=90.0']
    node = subprocess.Popen(ros_cmd('skirt_ros.skirt_node', node_params),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    node_stat = ProcStat(node.pid)
    load_before = os.getloadavg()
    trials = []
    if args.soak_s:
        plan = [(1.0, max(1, math.ceil(args.soak_s * args.rpm / 120.0)))]
    else:
        plan = [(factor, args.cycles) for factor in args.rate_factors]
    try:
        before = probe.settled(60.0)
        base = counters(before)
        for factor, cycles in plan:
            trial, base = run_trial(args, factor, probe, node_stat, base, cycles)
            trials.append(trial)
            print(json.dumps(trial), file=sys.stderr, flush=True)
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(20)
        probe.close()
        context.try_shutdown()
        lock.close()
    free = [t['achieved_rate_hz_per_topic'] for t in trials if t['loss_free']]
    design_hz = args.rpm * 6.0 / RESOLUTION_DEG
    report = {
        'command': shlex.join([sys.executable] + sys.argv),
        'machine': f'{platform.machine()} {os.cpu_count()} cores',
        'load_average_before': [round(x, 2) for x in load_before],
        'load_average_after': [round(x, 2) for x in os.getloadavg()],
        'node_parameters': node_params,
        'input': (f'CrankPressureBlock of {args.block_samples} samples' if args.block_samples
                  else 'per-sample topics'),
        'design_rate_hz_per_topic': design_hz,
        'highest_loss_free_rate_hz_per_topic': max(free) if free else 0.0,
        # The virtual engine paces itself to within 1 % (start-up and the closing sample
        # count in the elapsed time): a trial at >= 99 % of the design rate counts.
        'design_load_loss_free': any(
            t['loss_free'] and t['achieved_rate_hz_per_topic'] >= 0.99 * design_hz
            for t in trials),
        'trials': trials,
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
