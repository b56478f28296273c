"""
Run virtual_engine and skirt_node as two ROS processes for a few cycles; print each cycle.

Both run on a free ROS domain with localhost discovery. The node writes the MCAP log
and the Rerun recording into the output directory. When the solver is slower than
real time, the virtual engine runs slower (rate_factor < 1) so no input is lost.

Startup handshake: the demo starts the node, waits for its /skirt/status ``ready``
(kernels loaded, readers made) and for its own /skirt/cycle reader to match the node,
then starts the engine with wait_for_node, which publishes only once the node's readers
hear it. /skirt/cycle is transient local, so a summary published before a match still
arrives. The demo ends on the last cycle, or as soon as the engine has finished and the
node is idle; it then counts the inputs in the node's log against those the engine sent.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from skirt_ros import topics
from skirt_ros.core.config import ConfigError
from skirt_ros.processes import reserve_domain_id, stop_process

TABLE = ('cycle', 'n_steps', 'fmep_pa', 'friction_work_j', 'mean_power_loss_w', 'min_moft_m',
         'max_hydrodynamic_pressure_pa', 'periodic_residual')
# The node's input topics in the root namespace, as its log records them.
CRANK_TOPIC = topics.absolute(topics.CRANK_ANGLE)
PRESSURE_TOPIC = topics.absolute(topics.CYLINDER_PRESSURE)
RATE_FACTOR_MAX = 1000.0    # virtual_engine's rate_factor range: (0, 1000]
ENGINE_EXIT_S = 10.0        # time the engine has to exit by itself once every cycle is in


def add_arguments(parser):
    """Add the demo's options."""
    parser.add_argument('--cycles', type=int, default=3, help='engine cycles (default 3)')
    parser.add_argument('--rpm', type=float, default=1000.0, help='engine speed (1000)')
    parser.add_argument('--oil', default='SAE-30', help='oil.name (SAE-30)')
    parser.add_argument('--out', default='out/demo', help='output directory (out/demo)')
    parser.add_argument('--rate-factor', default='auto',
                        help="virtual engine speed-up: a number, or 'auto' (real time if the "
                             'solver keeps up, else slower)')
    parser.add_argument('--config', help='params file (default: the packaged one)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a skirt_solver parameter, e.g. grid.n_axial=16')
    parser.add_argument('--rigid', action='store_true',
                        help='elastic.enabled = false: the node solves the rigid skirt')
    parser.add_argument('--no-rerun', action='store_true', help='no Rerun recording')
    parser.add_argument('--timeout-s', type=float, default=0.0,
                        help='give up after this long (0 = estimated from the solver speed)')


def lock_free_domain_id():
    """Reserve a ROS domain id no test or other demo holds (from the top down)."""
    return reserve_domain_id(range(101, 0, -1))


def solver_step_s(config, n_warmup=3):
    """
    Measure the mean wall time of a solver step over one whole cycle on this machine.

    A whole cycle, since the firing window's sub-steps make its steps cost about three
    times the others': steps before it alone read 0.5 ms where the cycle's mean was 0.76.
    """
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    sim = Simulation.from_config(config)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    step = config.solver.step_deg
    n_timed = config.solver.steps_per_cycle
    t0 = 0.0
    for k in range(n_warmup + n_timed):
        if k == n_warmup:
            t0 = time.perf_counter()
        angle = (k * step) % 720.0
        sim.step(angle, model.pressure_pa(angle), config.engine.speed_rpm)
    return (time.perf_counter() - t0) / n_timed


def choose_rate_factor(step_s, step_deg, rpm, margin=0.5):
    """Real time when a step is solved in margin x its engine time, else that much slower."""
    engine_step_s = step_deg / (6.0 * rpm)
    return min(1.0, margin * engine_step_s / step_s)


def _ros_args(params_file, params):
    args = ['--ros-args', '--params-file', str(params_file)]
    for key, value in params:
        args += ['-p', f'{key}:={value}']
    return args


def _row(summary, steps_per_cycle):
    """One table row; a partial cycle says so (its figures are not a whole cycle's)."""
    cells = [f'{summary.cycle:>5d}', f'{summary.n_steps:>12d}']
    for name in TABLE[2:]:
        cells.append(f'{getattr(summary, name):>{max(12, len(name))}.4g}')
    if not summary.complete:
        cells.append(f'  partial: {summary.n_steps} of {steps_per_cycle} steps')
    return ' '.join(cells)


def parse_rate_factor(text):
    """Return the rate factor of --rate-factor ('auto' = None); ValueError naming the range."""
    if text == 'auto':
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value <= RATE_FACTOR_MAX:
        raise ValueError(f'--rate-factor {text!r}: must be auto or a number in (0, '
                         f'{RATE_FACTOR_MAX:g}] (engine time per wall time)')
    return value


def prepare_out_dir(out):
    """Create the output directory and check that a file can be written in it (OSError)."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryFile(dir=out):
        pass


def run(args):
    """Run the demo; 0 when every cycle was solved whole, no input was lost, both exited."""
    from skirt_ros.io.config_file import apply_overrides, default_config_dir, load_oils
    from skirt_ros.io.config_file import load_params
    from skirt_ros.core.config import SimConfig
    from skirt_ros.virtual_engine import EngineSchedule
    if args.cycles < 1:
        print(f'skirt demo: --cycles {args.cycles}: must be >= 1', file=sys.stderr)
        return 2
    if not (math.isfinite(args.timeout_s) and args.timeout_s >= 0):
        print(f'skirt demo: --timeout-s {args.timeout_s:g}: must be >= 0 s (0 = estimated)',
              file=sys.stderr)
        return 2
    try:
        requested_rate = parse_rate_factor(args.rate_factor)
    except ValueError as err:
        print(f'skirt demo: {err}', file=sys.stderr)
        return 2
    params_file = Path(args.config) if args.config else default_config_dir() / 'skirt.yaml'
    overrides = [f'oil.name={args.oil}', f'engine.speed_rpm={args.rpm}'] + list(args.set)
    if args.rigid:
        overrides.append('elastic.enabled=false')
    try:
        flat = apply_overrides(load_params(params_file, 'skirt_solver'), overrides)
        config = SimConfig.from_flat(flat, load_oils())
        engine_flat = load_params(params_file, 'virtual_engine')
        schedule = EngineSchedule(args.rpm, float(engine_flat.get('resolution_deg', 1.0)),
                                  cycles=args.cycles)
    except ConfigError as err:
        print(f'skirt demo: {err}', file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        prepare_out_dir(out)
    except OSError as err:
        print(f'skirt demo: --out {args.out}: cannot write there '
              f'({err.strerror or err})', file=sys.stderr)
        return 2
    step_s = solver_step_s(config)
    budget_s = config.solver.step_deg / (6.0 * args.rpm)
    if requested_rate is None:
        rate_factor = choose_rate_factor(step_s, config.solver.step_deg, args.rpm)
    else:
        rate_factor = requested_rate
    print(f'solver: {step_s * 1e3:.2f} ms per {config.solver.step_deg:g} deg step on '
          f'{config.grid.n_axial}x{config.grid.n_circumferential} nodes per land; real time '
          f'at {args.rpm:g} rpm needs {budget_s * 1e3:.2f} ms')
    if requested_rate is None and rate_factor < 1.0:
        # The node's step (its Rerun recording and log, two cores shared with the engine)
        # costs more than this offline one: README, "Real time with the elastic skirt".
        print(f'that is more than half of a step in real time, which the node needs beside '
              f'its log, Rerun and the engine: the virtual engine runs at rate_factor '
              f'{rate_factor:.3g} (engine time = {rate_factor:.3g} x wall time) so that no '
              'input is lost')
    mcap_path, rrd_path = out / 'demo.mcap', out / 'demo.rrd'
    node_params = [(k, v) for k, v in (o.split('=', 1) for o in overrides)]
    node_params += [('mcap_path', mcap_path), ('step_queue_size', 144 * args.cycles + 16)]
    if not args.no_rerun:
        node_params += [('rerun', 'save'), ('rerun_target', rrd_path)]
    engine_params = [('engine.speed_rpm', args.rpm), ('cycles', args.cycles),
                     ('rate_factor', rate_factor), ('wait_for_subscribers', 1),
                     ('wait_for_node', 'true')]
    timeout_s = args.timeout_s or (60.0 + 3.0 * args.cycles * 720.0 / config.solver.step_deg
                                   * max(step_s, budget_s / rate_factor))
    domain_id, lock = lock_free_domain_id()
    demo = DemoRun(params_file, domain_id, args.cycles, config.solver.steps_per_cycle)
    try:
        ok = demo.run(node_params, engine_params, timeout_s)
    finally:
        lock.close()
    ok = _check_log(mcap_path, schedule.n_samples) and ok
    for path in (mcap_path, None if args.no_rerun else rrd_path):
        if path is not None and path.exists():
            print(f'wrote {path} ({path.stat().st_size / 1e6:.2f} MB)')
    if not args.no_rerun and rrd_path.exists():
        print(f'view it: rerun {rrd_path}')
    return 0 if ok else 1


def _check_log(mcap_path, n_sent):
    """Count the inputs the node logged against those the engine sent; True if all are in."""
    from skirt_ros.io import mcap_read
    if not mcap_path.exists():
        print(f'skirt demo: no log at {mcap_path}', file=sys.stderr)
        return False
    counts = {CRANK_TOPIC: 0, PRESSURE_TOPIC: 0}
    try:
        for m in mcap_read.read_messages(mcap_path, list(counts)):
            counts[m.topic] += 1
    except (mcap_read.McapReadError, OSError, ValueError) as err:
        print(f'skirt demo: {mcap_path}: {err}', file=sys.stderr)
        return False
    print(f'log: {counts[CRANK_TOPIC]} of {n_sent} crank-angle and {counts[PRESSURE_TOPIC]} '
          f'of {n_sent} pressure samples the engine sent')
    if all(n == n_sent for n in counts.values()):
        return True
    print(f'skirt demo: the log misses {2 * n_sent - sum(counts.values())} input samples',
          file=sys.stderr)
    return False


class DemoRun:
    """The two child processes and the demo's own ROS node (cycle, status, diagnostics)."""

    def __init__(self, params_file, domain_id, cycles, steps_per_cycle):
        """Prepare; run() starts everything."""
        self.params_file = params_file
        self.domain_id = domain_id
        self.cycles = cycles
        self.steps_per_cycle = steps_per_cycle
        self.summaries = []
        self.status = None
        self.idle_since = None  # monotonic time of the first idle /diagnostics after the engine
        self.engine_done_at = None

    def _on_diagnostics(self, msg):
        if self.engine_done_at is None:
            return
        solver = [s for s in msg.status if s.name == 'skirt_solver: solver']
        if not solver:
            return
        values = {kv.key: kv.value for kv in solver[0].values}
        idle = values.get('steps_queued') == '0' and values.get(
            'steps_waiting_for_pressure') == '0'
        if not idle:
            self.idle_since = None
        elif self.idle_since is None and time.monotonic() > self.engine_done_at + 0.5:
            self.idle_since = time.monotonic()

    def run(self, node_params, engine_params, timeout_s):
        """Run both processes; True when every cycle arrived and both exited cleanly."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from skirt_msgs.msg import CycleSummary
        from skirt_ros import node_status
        from skirt_ros.io.messages import cycle_msg_to_summary
        from skirt_ros.qos import CYCLE_QOS
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        env.pop('ROS_STATIC_PEERS', None)
        print(f'ROS domain {self.domain_id}, localhost only')
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=self.domain_id)
        node = rclpy.create_node('skirt_demo', context=context)
        self.cycle_sub = node.create_subscription(
            CycleSummary, topics.CYCLE,
            lambda m: self.summaries.append(cycle_msg_to_summary(m)), CYCLE_QOS)
        node.create_subscription(DiagnosticStatus, node_status.STATUS_TOPIC,
                                 lambda m: setattr(self, 'status', m), node_status.STATUS_QOS)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.solver = self._start('skirt_ros.skirt_node', node_params, env)
        self.engine = None
        ok = False
        try:
            ok = self._loop(lambda: self._start('skirt_ros.virtual_engine', engine_params, env),
                            timeout_s)
        except KeyboardInterrupt:
            print('skirt demo: interrupted', file=sys.stderr)
        finally:
            if ok:      # the engine ends by itself after its last sample: let it
                try:
                    self.engine.wait(ENGINE_EXIT_S)
                except subprocess.TimeoutExpired:
                    pass
            rc_engine = stop_process(self.engine) if self.engine is not None else 0
            rc_solver = stop_process(self.solver)
            self.executor.shutdown()
            node.destroy_node()
            context.try_shutdown()
        if rc_solver != 0 or rc_engine not in (0, -signal.SIGINT):
            print(f'skirt demo: skirt_node exited with {rc_solver}, virtual_engine with '
                  f'{rc_engine}', file=sys.stderr)
            ok = False
        return ok

    def _start(self, module, params, env):
        return subprocess.Popen([sys.executable, '-m', module]
                                + _ros_args(self.params_file, params), env=env)

    def _node_ready(self):
        """Tell whether the node is ready and this demo's /skirt/cycle reader hears it."""
        from skirt_ros import node_status
        return (self.status is not None
                and node_status.status_values(self.status).get('state') == node_status.READY
                and self.cycle_sub.get_publisher_count() >= 1)

    def _loop(self, start_engine, timeout_s):
        """Spin until every cycle is in, a child fails, the node idles or time is up."""
        end = time.monotonic() + timeout_s
        printed = 0
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.1)
            while printed < len(self.summaries):
                print(_row(self.summaries[printed], self.steps_per_cycle), flush=True)
                printed += 1
            if len(self.summaries) >= self.cycles:
                return True
            if self.solver.poll() is not None:
                print(f'skirt demo: skirt_node exited with {self.solver.returncode}',
                      file=sys.stderr)
                return False
            if self.engine is None:
                if self._node_ready():
                    print(_header(), flush=True)
                    self.engine = start_engine()
                continue
            rc = self.engine.poll()
            if rc not in (None, 0):
                print(f'skirt demo: virtual_engine exited with {rc}', file=sys.stderr)
                return False
            if rc == 0 and self.engine_done_at is None:
                self.engine_done_at = time.monotonic()
            if self.idle_since is not None and time.monotonic() > self.idle_since + 1.0:
                print(f'skirt demo: the engine has finished and the node is idle with '
                      f'{len(self.summaries)} of {self.cycles} cycles', file=sys.stderr)
                return False
        what = 'waiting for the node to be ready' if self.engine is None else (
            f'with {len(self.summaries)} of {self.cycles} cycles')
        print(f'skirt demo: timed out after {timeout_s:.0f} s {what}', file=sys.stderr)
        return False


def _header():
    return ' '.join(f'{name:>{max(12, len(name)) if i else 5}}' for i, name in enumerate(TABLE))
