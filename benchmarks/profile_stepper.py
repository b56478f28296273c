"""
Where a crank step's time goes: a `perf` profile of the stepper with named numba functions.

perf cannot name JIT code, so this script compiles the kernels afresh (numba's
on-disk cache keeps no symbol addresses), writes /tmp/perf-<pid>.map with the
address of every compiled function, and runs `perf record` on itself while it
steps the default case. Prints JSON: the share of the samples per group (land
solves, Newton, allocation, Python, ...) and the top functions. Needs `perf`;
takes about 4 minutes (the compile).
Usage: python benchmarks/profile_stepper.py [--seconds 5] [--top 15] [--set key=value]
"""

import argparse
import json
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
import tempfile
import time

# Groups of symbols, first match wins (perf's symbol names: numba mangles module paths).
GROUPS = (
    ('land solves', r'land_kernel'),
    ('newton', r'newton_kernel'),
    ('step arithmetic', r'step_kernels|substep_kernel|contact'),
    ('allocation and reference counts', r'NRT_|malloc|free|memset|memmove|unlink_chunk'),
    ('python interpreter', r'^_?Py|^py|_Py|^visit_|^gc_|dict|tuple|unicode|list_|type_'),
)


def _perf_map(path):
    """Write a perf map of every compiled function of skirt_ros; return how many."""
    from numba.core.dispatcher import Dispatcher
    entries = set()
    for name, module in list(sys.modules.items()):
        if not name.startswith('skirt_ros'):
            continue
        for value in vars(module).values():
            if not isinstance(value, Dispatcher):
                continue
            for cres in value.overloads.values():
                library = cres.library
                engine = library._codegen._engine
                for fn in library._final_module.functions:
                    address = 0 if fn.is_declaration else engine.get_function_address(fn.name)
                    if address:
                        entries.add((address, fn.name))
    entries = sorted(entries)
    with open(path, 'w') as f:
        for i, (address, name) in enumerate(entries):
            size = entries[i + 1][0] - address if i + 1 < len(entries) else 4096
            f.write(f'{address:x} {min(size, 1 << 20):x} {name}\n')
    return len(entries)


def _short(symbol):
    """module.function of a numba-mangled symbol (_ZN9skirt_ros4core11land_kernel...)."""
    if not symbol.startswith('_ZN'):
        return symbol
    names, rest = [], symbol[3:]
    while rest[:1].isdigit():   # length-prefixed names, then numba's B... suffix
        digits = re.match(r'\d+', rest).group()
        names.append(rest[len(digits):len(digits) + int(digits)])
        rest = rest[len(digits) + int(digits):]
    return '.'.join(names[2:] if names[:2] == ['skirt_ros', 'core'] else names) or symbol


def _report(data_path, top):
    """Shares per group and the top symbols of a perf.data file."""
    text = subprocess.run(
        ['perf', 'report', '-i', data_path, '--stdio', '--no-children', '--sort', 'symbol',
         '-g', 'none'], capture_output=True, text=True, check=True).stdout
    rows = []
    for line in text.splitlines():
        match = re.match(r'\s*([\d.]+)%\s+\[\.\]\s+(\S+)', line)
        if match:
            rows.append((float(match.group(1)), match.group(2)))
    groups = {name: 0.0 for name, _ in GROUPS}
    groups['other'] = 0.0
    for share, symbol in rows:
        for name, pattern in GROUPS:
            if re.search(pattern, symbol):
                groups[name] += share
                break
        else:
            groups['other'] += share
    merged = {}
    for share, symbol in rows:
        key = _short(symbol)
        merged[key] = merged.get(key, 0.0) + share
    best = sorted(merged.items(), key=lambda kv: -kv[1])[:top]
    return ({k: round(v, 1) for k, v in groups.items()},
            [{'function': k, 'percent': round(v, 2)} for k, v in best])


def main(argv=None):
    """Compile, map, profile the stepping loop; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='length of the profile')
    parser.add_argument('--top', type=int, default=15, help='functions listed')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='configuration override (as for skirt sim)')
    args = parser.parse_args(argv)
    if 'NUMBA_CACHE_DIR' not in os.environ:   # a fresh cache: compiled code keeps its names
        os.environ['NUMBA_CACHE_DIR'] = tempfile.mkdtemp(prefix='skirt_profile_numba_')
        os.execv(sys.executable, [sys.executable] + sys.argv)
    from threadpoolctl import threadpool_limits
    from skirt_ros.core.pressure_model import CylinderPressureModel
    from skirt_ros.core.simulation import Simulation
    from skirt_ros.io.config_file import load_sim_config
    threadpool_limits(1)
    config = load_sim_config(overrides=args.set)
    sim = Simulation.from_config(config)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    n = config.solver.steps_per_cycle
    inputs = [(k * config.solver.step_deg, float(model.pressure_pa(k * config.solver.step_deg)))
              for k in range(n)]

    def cycle():
        for angle, pressure in inputs:
            sim.step(angle, pressure, config.engine.speed_rpm)
        sim.close_cycle()
    t0 = time.perf_counter()
    cycle()
    compile_s = time.perf_counter() - t0
    n_functions = _perf_map(f'/tmp/perf-{os.getpid()}.map')
    data_path = str(Path(tempfile.mkdtemp(prefix='skirt_profile_')) / 'perf.data')
    perf = subprocess.Popen(['perf', 'record', '-q', '-F', '4000', '-p', str(os.getpid()),
                             '-o', data_path, '--', 'sleep', str(args.seconds)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5)
    steps, t0 = 0, time.perf_counter()
    while perf.poll() is None:
        cycle()
        steps += n
    wall_s = time.perf_counter() - t0
    groups, functions = _report(data_path, args.top)
    print(json.dumps({
        'command': 'python benchmarks/profile_stepper.py ' + ' '.join(
            shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)),
        'compile_s': round(compile_s, 1),
        'functions_mapped': n_functions,
        'ms_per_step_while_profiled': round(1e3 * wall_s / steps, 3),
        'percent_by_group': groups,
        'top_functions': functions,
    }, indent=1))
    os.remove(f'/tmp/perf-{os.getpid()}.map')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
