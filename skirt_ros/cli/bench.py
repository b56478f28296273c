"""
Measure solver speed: steps per second and real-time factor on one BLAS thread (JSON).

Each timed cycle is timed on its own and the figures are the median cycle
(with the fastest and slowest), since a shared machine is noisy.
"""

import datetime
import json
import math
import os
import shlex
import statistics
import sys
import time

from skirt_ros.cli.json_output import check_json_path, STDOUT
from skirt_ros.cli.sim import add_config_arguments, add_film_every_argument, integer_at_least
from skirt_ros.cli.sim import load_case
from skirt_ros.core.simulation import Simulation


def add_arguments(parser):
    """Add the options of `skirt bench`."""
    add_config_arguments(parser)
    parser.add_argument('--warmup-cycles', type=integer_at_least(0), default=1,
                        help='cycles run before timing (start-up transient)')
    parser.add_argument('--cycles', type=integer_at_least(1), default=5,
                        help='timed cycles, each timed on its own (the figures are medians: '
                        'a shared machine is noisy)')
    parser.add_argument('--json', metavar='PATH',
                        help="also write the figures to PATH ('-': standard output only)")
    parser.add_argument('--rerun', choices=('off', 'save'), default='off',
                        help='time with the Rerun sink saving to a temporary .rrd')
    add_film_every_argument(parser, 'with --rerun save: the film fields')


def _timed_cycles(sim, config, pressure, cycles, on_step=None):
    """Return the wall time, CPU time and step count of whole cycles at the configured speed."""
    speed = config.engine.speed_rpm
    n = config.solver.steps_per_cycle
    # The inputs are ready before the clock starts, as samples from the bench are.
    inputs = [(k * config.solver.step_deg, float(pressure.pressure_pa(k * config.solver.step_deg)))
              for k in range(n)]
    t0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(cycles):
        for phi, p_cyl in inputs:
            step = sim.step(phi, p_cyl, speed)
            if on_step is not None:
                on_step(step)
        sim.close_cycle()
    return time.perf_counter() - t0, time.process_time() - cpu0, cycles * n


def _per_step(work, steps, walls):
    """Mean of the stepper's work counts (a SolverWork of the timed cycles) per timed step."""
    return {name: count / (steps * len(walls)) for name, count in work._asdict().items()}


def run(args):
    """Run `skirt bench`; print JSON figures and the command that produced them."""
    from threadpoolctl import threadpool_limits
    problem = check_json_path(args.json)
    if problem:
        print(f'skirt bench: {problem}', file=sys.stderr)
        return 2
    case = load_case(args, 'bench')
    if case is None:
        return 2
    config, pressure = case
    sink = None
    with threadpool_limits(limits=1):
        sim = Simulation.from_config(config)
        _timed_cycles(sim, config, pressure, args.warmup_cycles)
        on_step = None
        if args.rerun == 'save':
            from skirt_ros.io.rerun_sink import RerunSink
            from skirt_ros.core.sinks import SinkList
            sink = RerunSink.temporary_file()
            on_step = SinkList([sink], film_every_n_steps=args.film_every_n_steps).on_step
        walls, cpus = [], []
        work_before = sim.solver_work()
        for _ in range(args.cycles):
            wall_s, cpu_s, steps = _timed_cycles(sim, config, pressure, 1, on_step)
            walls.append(wall_s)
            cpus.append(cpu_s)
        work = type(work_before)(*(b - a for a, b in zip(work_before, sim.solver_work())))
        if sink is not None:
            sink.close()
    wall_s = statistics.median(walls)
    step_engine_s = math.radians(config.solver.step_deg) / (
        2.0 * math.pi * config.engine.speed_rpm / 60.0)
    per_step = _per_step(work, steps, walls)
    figures = {
        'command': 'skirt bench ' + ' '.join(shlex.quote(a) for a in sys.argv[2:]),
        'grid': [config.grid.n_axial, 2 * config.grid.n_circumferential],
        'step_deg': config.solver.step_deg,
        'speed_rpm': config.engine.speed_rpm,
        'skirt_model': sim.skirt_description,
        'rerun': args.rerun,
        'film_every_n_steps': args.film_every_n_steps,
        'steps_per_cycle': steps,
        'cycles_timed': len(walls),
        'wall_s_per_cycle': walls,
        'steps_per_second': steps / wall_s,
        'ms_per_step': 1e3 * wall_s / steps,
        'ms_per_step_min': 1e3 * min(walls) / steps,
        'ms_per_step_max': 1e3 * max(walls) / steps,
        # The process's CPU time (time.process_time) per step, median cycle: a busy machine
        # disturbs it less than the wall time (which includes waiting for a core).
        'cpu_ms_per_step': 1e3 * statistics.median(cpus) / steps,
        'cpu_ms_per_step_min': 1e3 * min(cpus) / steps,
        'real_time_factor': steps * step_engine_s / wall_s,
        # Work per step, which does not drift with the machine's speed as the times do.
        'substeps_per_step': per_step['substeps'],
        'land_solves_per_step': per_step['land_solves'],
        'factorizations_per_step': per_step['factorizations'],
        'blas_threads': 1,
        # The machine's phase beside the figures: its speed drifts about 2x within minutes.
        'utc': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M:%S'),
        'load_average_1min': round(os.getloadavg()[0], 2),
    }
    text = json.dumps(figures, indent=1)
    print(text)
    if args.json and args.json != STDOUT:   # '-': the JSON above is on stdout already
        with open(args.json, 'w') as f:
            f.write(text + '\n')
    return 0
