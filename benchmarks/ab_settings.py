"""
Two settings of one case, timed in turn cycle by cycle in one process (JSON).

The shared VM's speed drifts by up to 2x within minutes, so two runs one after
the other can differ by more than what they compare. Here both Simulations
step the same cycle inputs, one cycle each in turn (A, B, A, B, ...), after a
warm-up cycle each: the ratio of each pair of neighbouring cycles sees the same
minute. Prints each arm's median CPU ms per step and its land solves per step,
and the median and range of the per-pair ratios B / A.
Usage: python benchmarks/ab_settings.py --a KEY=VALUE ... --b KEY=VALUE ... [--pairs 10]
       [key=value ...]   (the case both arms share)
"""

import argparse
import json
import statistics
import time

from skirt_ros.core.newton_kernel import LAND_SOLVES
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from threadpoolctl import threadpool_limits


def _arm(overrides):
    """A Simulation of the case with overrides, its cycle inputs and speed."""
    config = load_sim_config(None, overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    step = config.solver.step_deg
    inputs = [(k * step, float(model.pressure_pa(k * step)))
              for k in range(config.solver.steps_per_cycle)]
    return Simulation.from_config(config), inputs, config.engine.speed_rpm


def _cycle(arm):
    """Step one cycle; return its CPU ms per step and land solves per step."""
    sim, inputs, rpm = arm
    solves0 = sim.solver_counts[LAND_SOLVES]
    t0 = time.process_time()
    for phi, p_cyl in inputs:
        sim.step(phi, p_cyl, rpm)
    sim.close_cycle()
    n = len(inputs)
    return 1e3 * (time.process_time() - t0) / n, (sim.solver_counts[LAND_SOLVES] - solves0) / n


def main(argv=None):
    """Time the two arms in turn; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--a', nargs='*', default=[], metavar='KEY=VALUE')
    parser.add_argument('--b', nargs='*', default=[], metavar='KEY=VALUE')
    parser.add_argument('--pairs', type=int, default=10)
    parser.add_argument('case', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    with threadpool_limits(1):
        arms = [_arm(args.case + args.a), _arm(args.case + args.b)]
        for arm in arms:        # warm-up: the start and the compiled kernels
            _cycle(arm)
        times, solves = ([], []), ([], [])
        for _ in range(args.pairs):
            for k, arm in enumerate(arms):
                ms, ls = _cycle(arm)
                times[k].append(ms)
                solves[k].append(ls)
    ratios = [b / a for a, b in zip(*times)]
    print(json.dumps({
        'command': 'python benchmarks/ab_settings.py ' + ' '.join(
            ['--a', *args.a, '--b', *args.b, '--pairs', str(args.pairs), *args.case]),
        'utc': time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime()),
        'a_cpu_ms_per_step': round(statistics.median(times[0]), 3),
        'b_cpu_ms_per_step': round(statistics.median(times[1]), 3),
        'a_land_solves_per_step': round(statistics.median(solves[0]), 3),
        'b_land_solves_per_step': round(statistics.median(solves[1]), 3),
        'b_over_a_median': round(statistics.median(ratios), 3),
        'b_over_a_range': [round(min(ratios), 3), round(max(ratios), 3)]}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
