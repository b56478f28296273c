"""
Run virtual_engine and skirt_node as two ROS processes for a few cycles; print each cycle.

Both run on a free ROS domain with localhost discovery. The node writes the MCAP log
and the Rerun recording into the output directory. When the solver is slower than
real time, the virtual engine runs slower (rate_factor < 1) so no input is lost.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from skirt_ros import topics
from skirt_ros.core.config import ConfigError
from skirt_ros.processes import reserve_domain_id, stop_process

TABLE = ('cycle', 'fmep_pa', 'friction_work_j', 'mean_power_loss_w', 'min_moft_m',
         'max_hydrodynamic_pressure_pa', 'periodic_residual')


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
    parser.add_argument('--no-rerun', action='store_true', help='no Rerun recording')
    parser.add_argument('--timeout-s', type=float, default=0.0,
                        help='give up after this long (0 = estimated from the solver speed)')


def lock_free_domain_id():
    """Reserve a ROS domain id no test or other demo holds (from the top down)."""
    return reserve_domain_id(range(101, 0, -1))


def solver_step_s(config, n_warmup=3, n_timed=6):
    """Measure the wall time of one solver step on this machine (median of n_timed)."""
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    sim = Simulation.from_config(config)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    step = config.solver.step_deg
    times = []
    for k in range(n_warmup + n_timed):
        angle = (300.0 + k * step) % 720.0  # around firing TDC, the costly part
        t0 = time.perf_counter()
        sim.step(angle, model.pressure_pa(angle), config.engine.speed_rpm)
        times.append(time.perf_counter() - t0)
    return sorted(times[n_warmup:])[n_timed // 2]


def choose_rate_factor(step_s, step_deg, rpm, margin=0.5):
    """Real time when a step is solved in margin x its engine time, else that much slower."""
    engine_step_s = step_deg / (6.0 * rpm)
    return min(1.0, margin * engine_step_s / step_s)


def _ros_args(params_file, params):
    args = ['--ros-args', '--params-file', str(params_file)]
    for key, value in params:
        args += ['-p', f'{key}:={value}']
    return args


def _row(summary):
    cells = [f'{summary.cycle:>5d}']
    for name in TABLE[1:]:
        cells.append(f'{getattr(summary, name):>{max(12, len(name))}.4g}')
    return ' '.join(cells)


def run(args):
    """Run the demo; 0 when every cycle was solved and both processes exited cleanly."""
    from skirt_ros.io.config_file import apply_overrides, default_config_dir, load_oils
    from skirt_ros.io.config_file import load_params
    from skirt_ros.core.config import SimConfig
    if args.cycles < 1:
        print('skirt demo: --cycles must be >= 1', file=sys.stderr)
        return 2
    params_file = Path(args.config) if args.config else default_config_dir() / 'skirt.yaml'
    overrides = [f'oil.name={args.oil}', f'engine.speed_rpm={args.rpm}'] + list(args.set)
    try:
        flat = apply_overrides(load_params(params_file, 'skirt_solver'), overrides)
        config = SimConfig.from_flat(flat, load_oils())
    except ConfigError as err:
        print(f'skirt demo: {err}', file=sys.stderr)
        return 2
    step_s = solver_step_s(config)
    budget_s = config.solver.step_deg / (6.0 * args.rpm)
    if args.rate_factor == 'auto':
        rate_factor = choose_rate_factor(step_s, config.solver.step_deg, args.rpm)
    else:
        rate_factor = float(args.rate_factor)
    print(f'solver: {step_s * 1e3:.1f} ms per {config.solver.step_deg:g} deg step on '
          f'{config.grid.n_axial}x{config.grid.n_circumferential} nodes per land; real time '
          f'at {args.rpm:g} rpm needs {budget_s * 1e3:.2f} ms')
    if rate_factor < 1.0:
        print(f'the solver is slower than real time: the virtual engine runs at rate_factor '
              f'{rate_factor:.3g} (engine time = {rate_factor:.3g} x wall time) so that no '
              'input is lost')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap_path, rrd_path = out / 'demo.mcap', out / 'demo.rrd'
    for path in (mcap_path, rrd_path):
        if path.exists():
            path.unlink()
    node_params = [(k, v) for k, v in (o.split('=', 1) for o in overrides)]
    node_params += [('mcap_path', mcap_path), ('step_queue_size', 144 * args.cycles + 16)]
    if not args.no_rerun:
        node_params += [('rerun', 'save'), ('rerun_target', rrd_path)]
    engine_params = [('engine.speed_rpm', args.rpm), ('cycles', args.cycles),
                     ('rate_factor', rate_factor), ('wait_for_subscribers', 1)]
    timeout_s = args.timeout_s or (60.0 + 3.0 * args.cycles * 720.0 / config.solver.step_deg
                                   * max(step_s, budget_s / rate_factor))
    domain_id, lock = lock_free_domain_id()
    try:
        return _run_processes(params_file, node_params, engine_params, domain_id, args.cycles,
                              timeout_s, mcap_path, None if args.no_rerun else rrd_path)
    finally:
        lock.close()


def _run_processes(params_file, node_params, engine_params, domain_id, cycles, timeout_s,
                   mcap_path, rrd_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from skirt_msgs.msg import CycleSummary
    from skirt_ros.io.messages import cycle_msg_to_summary
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_STATIC_PEERS', None)
    print(f'ROS domain {domain_id}, localhost only; outputs in {mcap_path.parent}/')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('skirt_demo', context=context)
    summaries = []
    node.create_subscription(CycleSummary, topics.CYCLE,
                             lambda m: summaries.append(cycle_msg_to_summary(m)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    python = sys.executable
    solver = subprocess.Popen([python, '-m', 'skirt_ros.skirt_node']
                              + _ros_args(params_file, node_params), env=env)
    engine = subprocess.Popen([python, '-m', 'skirt_ros.virtual_engine']
                              + _ros_args(params_file, engine_params), env=env)
    ok = False
    printed = 0
    end = time.monotonic() + timeout_s
    try:
        print(' '.join(f'{name:>{max(12, len(name)) if i else 5}}'
                       for i, name in enumerate(TABLE)), flush=True)
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.2)
            while printed < len(summaries):
                print(_row(summaries[printed]), flush=True)
                printed += 1
            if len(summaries) >= cycles:
                ok = True
                break
            if solver.poll() is not None or (engine.poll() not in (None, 0)):
                break
        else:
            print(f'skirt demo: timed out after {timeout_s:.0f} s with {len(summaries)} of '
                  f'{cycles} cycles', file=sys.stderr)
    except KeyboardInterrupt:
        print('skirt demo: interrupted', file=sys.stderr)
    finally:
        rc_engine = stop_process(engine)
        rc_solver = stop_process(solver)
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    if rc_solver != 0 or rc_engine not in (0, -signal.SIGINT):
        print(f'skirt demo: skirt_node exited with {rc_solver}, virtual_engine with '
              f'{rc_engine}', file=sys.stderr)
        ok = False
    for path in (mcap_path, rrd_path):
        if path is not None and path.exists():
            print(f'wrote {path} ({path.stat().st_size / 1e6:.2f} MB)')
    if rrd_path is not None and rrd_path.exists():
        print(f'view it: rerun {rrd_path}')
    return 0 if ok else 1
