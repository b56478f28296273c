"""
CPU per step of the node's solver process, fed over its pipe as the node's worker feeds it, no ROS.

Starts a ProcessSolver on the configured case (the elastic default unless KEY=VALUE
says otherwise), sends each cycle's 5 deg steps in batches of
solver_worker.BATCH_MAX_STEPS with up to IN_FLIGHT_MAX_STEPS in flight, the film of
every step or of none, and reads the child's CPU time from /proc. In the same
process it then times Simulation.step alone on the same inputs. Both rounds
alternate --rounds times. Through the node (benchmarks/bench_node_load.py) the solver
process costs more per step than either: this tells how much of that is the process
and its pipe, and how much is the machine shared with the node and the engine.
Prints JSON with the command that produced it.
Usage: python benchmarks/bench_solver_process.py [--cycles 4] [--rounds 2] [KEY=VALUE ...]
"""

import argparse
import json
import os
from pathlib import Path
import shlex
import statistics
import sys
import time


def child_cpu_s(pid):
    """User + system CPU seconds of process pid, from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def requests_of(config, pressure, cycle):
    """The StepRequests of one cycle at the configured speed, as the node makes them."""
    from skirt_ros.stepping import StepRequest
    n = config.solver.steps_per_cycle
    step = config.solver.step_deg
    return [StepRequest(step_index=cycle * n + k, crank_angle_deg=k * step, stamp_ns=k,
                        speed_rpm=config.engine.speed_rpm,
                        cylinder_pressure_pa=float(pressure.pressure_pa(k * step)))
            for k in range(n)]


def through_pipe(solver, config, pressure, cycles, film, first_cycle):
    """Step cycles through solver as SolverWorker does; return the child's CPU ms per step."""
    from skirt_ros.solver_worker import BATCH_MAX_STEPS, IN_FLIGHT_MAX_STEPS
    pid = solver._process.pid
    cpu0, in_flight = child_cpu_s(pid), []
    for cycle in range(first_cycle, first_cycle + cycles):
        requests = requests_of(config, pressure, cycle)
        for at in range(0, len(requests), BATCH_MAX_STEPS):
            batch = requests[at:at + BATCH_MAX_STEPS]
            solver.submit(batch, [film] * len(batch))
            in_flight.append(len(batch))
            while sum(in_flight) > IN_FLIGHT_MAX_STEPS:
                solver.collect()
                in_flight.pop(0)
    while in_flight:
        solver.collect()
        in_flight.pop(0)
    return 1e3 * (child_cpu_s(pid) - cpu0) / (cycles * config.solver.steps_per_cycle)


def in_process(simulation, config, pressure, cycles):
    """Step cycles on simulation here; return CPU ms per step."""
    t0 = time.process_time()
    for cycle in range(cycles):
        for r in requests_of(config, pressure, cycle):
            simulation.step(r.crank_angle_deg, r.cylinder_pressure_pa, r.speed_rpm)
            simulation.pop_cycle_summary()
    return 1e3 * (time.process_time() - t0) / (cycles * config.solver.steps_per_cycle)


def main(argv=None):
    """Alternate the rounds; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cycles', type=int, default=4, help='timed cycles per round')
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('overrides', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    from threadpoolctl import threadpool_limits
    from skirt_ros.core.compile_kernels import load_kernels
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    from skirt_ros.io.config_file import load_sim_config
    from skirt_ros.solver_process import ProcessSolver
    config = load_sim_config(None, args.overrides)
    pressure = CylinderPressureModel(config.engine, config.pressure_model)
    load_kernels()
    solver = ProcessSolver(config)
    figures = {'pipe_film_every_step': [], 'pipe_no_film': [], 'in_process': []}
    try:
        with threadpool_limits(limits=1):
            simulation = Simulation.from_config(config)
            in_process(simulation, config, pressure, 1)               # warm-up cycle
            through_pipe(solver, config, pressure, 1, True, 0)
            cycle = 1
            for _ in range(args.rounds):
                for key, film in (('pipe_film_every_step', True), ('pipe_no_film', False)):
                    figures[key].append(round(through_pipe(
                        solver, config, pressure, args.cycles, film, cycle), 3))
                    cycle += args.cycles
                figures['in_process'].append(round(
                    in_process(simulation, config, pressure, args.cycles), 3))
    finally:
        solver.close()
    print(json.dumps({
        'command': 'python benchmarks/bench_solver_process.py '
                   + ' '.join(shlex.quote(a) for a in sys.argv[1:]),
        'skirt_model': solver.skirt_description,
        'speed_rpm': config.engine.speed_rpm,
        'cpu_ms_per_step': figures,
        'medians': {k: statistics.median(v) for k, v in figures.items()},
        'load_average_1min': round(os.getloadavg()[0], 2),
        'utc': time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
