"""
CPU and wall time per crank step of whole cycles of a case, one BLAS thread (JSON).

CPU time (time.process_time) is what a shared machine's load distorts least;
run it alternately with another checkout's Python for an A/B, e.g.
`/work/main/.venv/bin/python benchmarks/cpu_per_step.py` then `.venv/bin/python ...`.
One warm-up cycle, then --cycles timed cycles, each on its own.
Usage: python benchmarks/cpu_per_step.py [--cycles 3] [key=value ...]
"""

import argparse
import json
import statistics
import time

import skirt_ros
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from threadpoolctl import threadpool_limits


def main(argv=None):
    """Time the cycles; print JSON with the work per step."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--cycles', type=int, default=3)
    parser.add_argument('overrides', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    config = load_sim_config(None, args.overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    n = config.solver.steps_per_cycle
    inputs = [(k * config.solver.step_deg, float(model.pressure_pa(k * config.solver.step_deg)))
              for k in range(n)]
    cpu, wall = [], []
    with threadpool_limits(1):
        sim = Simulation.from_config(config)
        for cycle in range(1 + args.cycles):
            t0, w0 = time.process_time(), time.perf_counter()
            for phi, p_cyl in inputs:
                sim.step(phi, p_cyl, config.engine.speed_rpm)
            sim.close_cycle()
            if cycle:
                cpu.append(1e3 * (time.process_time() - t0) / n)
                wall.append(1e3 * (time.perf_counter() - w0) / n)
    counts = sim.solver_counts / ((1 + args.cycles) * n)
    print(json.dumps({
        'code': skirt_ros.__file__.rsplit('/skirt_ros/', 1)[0], 'overrides': args.overrides,
        'cpu_ms_per_step': [round(v, 3) for v in cpu],
        'wall_ms_per_step': [round(v, 3) for v in wall],
        'cpu_ms_per_step_median': round(statistics.median(cpu), 3),
        'land_solves_per_step': round(float(counts[1]), 3),
        'factorizations_per_step': round(float(counts[0]), 3)}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
