"""
What one step's outcome costs on the pipe from the solver process: pickled as is, or packed.

Steps the default rigid case (30x8 grid per land) for a cycle, then times pickle.dumps
(the solver process) and pickle.loads (the node) of each step's StepOutcome, as the
dataclass with its seven arrays, as solver_process.pack_outcomes sends it, and as it
sends a step whose film no sink sends (film_every_n_steps > 1), in alternating rounds.
Prints JSON: microseconds per step at each end, and bytes.
Usage: python benchmarks/bench_outcome_pipe.py [--rounds 5]
"""

import argparse
import json
import os
import pickle
import shlex
import sys
import time


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--rounds', type=int, default=5)
    args = parser.parse_args(argv)
    from skirt_ros.core.compile_kernels import load_kernels
    from skirt_ros.core.simulation import Simulation
    from skirt_ros.io.config_file import load_sim_config
    from skirt_ros.solver_process import pack_outcomes, StepOutcome, unpack_outcomes
    load_kernels()
    simulation = Simulation.from_config(load_sim_config(overrides=['elastic.enabled=false']))
    outcomes = [StepOutcome(simulation.step(float(a), 1e5, 1000.0), None, False, 0.0, '')
                for a in range(0, 720, 5)]
    ways = {'dataclass': (lambda o: o, lambda o: o), 'packed': (pack_outcomes, unpack_outcomes),
            # A step whose film no sink sends (film_every_n_steps > 1): scalars and deformation.
            'packed_without_film': (lambda o: pack_outcomes(o, [False]), unpack_outcomes)}
    times = {way: {'send_us': [], 'receive_us': []} for way in ways}
    for _ in range(args.rounds):
        for way, (pack, unpack) in ways.items():
            t0 = time.perf_counter()
            data = [pickle.dumps(pack([o]), protocol=pickle.HIGHEST_PROTOCOL) for o in outcomes]
            t1 = time.perf_counter()
            for d in data:
                unpack(pickle.loads(d))
            t2 = time.perf_counter()
            times[way]['send_us'].append(round((t1 - t0) / len(outcomes) * 1e6, 1))
            times[way]['receive_us'].append(round((t2 - t1) / len(outcomes) * 1e6, 1))
            times[way]['bytes_per_step'] = len(data[0])
    print(json.dumps({'command': shlex.join([sys.executable] + sys.argv),
                      'load_average_1min': round(os.getloadavg()[0], 2),
                      'steps': len(outcomes), 'per_step': times}, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
