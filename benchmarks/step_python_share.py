"""
Where a crank step's wall time goes between the compiled kernel and the Python around it (JSON).

Wraps Simulation's per-step calls with timers: the kernel (`substep_kernel.advance`),
the rest of `_advance`, the StepResult (`_result`), the guards (`_unphysical`) and
`close_cycle`; the rest of `step` is the remainder. One warm-up cycle, then --cycles
timed ones, one BLAS thread. The wrappers add about 1 us per call.
Usage: python benchmarks/step_python_share.py [--cycles 3] [key=value ...]
(default: the rigid skirt at 6000 rpm, issue 15 item 1's case)
"""

import argparse
import json
import sys
import time

from skirt_ros.core import substep_kernel
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from threadpoolctl import threadpool_limits

DEFAULT_CASE = ['elastic.enabled=false', 'engine.speed_rpm=6000']
# (object attribute, figure name); 'sim.' ones are wrapped on the Simulation.
TIMED = (('kernel', 'kernel_us'), ('sim._advance', 'advance_us'),
         ('sim._result', 'step_result_us'), ('sim._unphysical', 'guards_us'),
         ('sim.close_cycle', 'close_cycle_us'))


def _wrap(owner, name, key, totals):
    inner = getattr(owner, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t0
    setattr(owner, name, timed)


def main(argv=None):
    """Time the steps and their parts; print JSON in us per step."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--cycles', type=int, default=3)
    parser.add_argument('overrides', nargs='*', metavar='KEY=VALUE')
    args = parser.parse_args(argv)
    overrides = args.overrides or DEFAULT_CASE
    config = load_sim_config(None, overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    n = config.solver.steps_per_cycle
    step_deg, rpm = config.solver.step_deg, config.engine.speed_rpm
    inputs = [(k * step_deg, float(model.pressure_pa(k * step_deg))) for k in range(n)]
    totals = {}
    with threadpool_limits(1):
        sim = Simulation.from_config(config)
        for phi, p_cyl in inputs:          # warm-up cycle, untimed
            sim.step(phi, p_cyl, rpm)
        _wrap(substep_kernel, 'advance', 'kernel_us', totals)
        for target, key in TIMED[1:]:
            _wrap(sim, target.split('.', 1)[1], key, totals)
        totals.clear()
        t0 = time.perf_counter()
        for _ in range(args.cycles):
            for phi, p_cyl in inputs:
                sim.step(phi, p_cyl, rpm)
        total = time.perf_counter() - t0
    steps = args.cycles * n
    out = {key: round(totals.get(key, 0.0) / steps * 1e6, 1) for _, key in TIMED}
    out['step_us'] = round(total / steps * 1e6, 1)
    out['advance_besides_kernel_us'] = round(out['advance_us'] - out['kernel_us'], 1)
    out['python_us'] = round(out['step_us'] - out['kernel_us'], 1)
    out['python_share'] = round(out['python_us'] / out['step_us'], 3)
    out['utc'] = time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())
    out['command'] = 'python benchmarks/step_python_share.py ' + ' '.join(sys.argv[1:])
    out['overrides'] = overrides
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
