"""
Run `skirt demo` several times in a row; count the runs that passed and the inputs logged.

A run passes when the demo exits 0: every input sample sent is in its MCAP log and the
cycles it asked for were summarized (cli/demo.py checks both). Prints JSON per run (on
stderr, as it goes) and a summary with the command that produced it.
Usage: python benchmarks/repeat_demo.py [--runs 20] [--rate-factor 1] [-- demo args...]
"""

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time


def one_run(demo_args, out_dir):
    """Run the demo once; return its exit code, wall time, inputs logged/sent, cycle 0."""
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, '-m', 'skirt_ros.cli.main', 'demo', '--no-rerun',
                           '--out', out_dir] + demo_args,
                          capture_output=True, text=True, timeout=900)
    text = proc.stdout + proc.stderr
    logged = re.search(r'log: (\d+) of (\d+) crank-angle and (\d+) ', text)
    rate = re.search(r'rate_factor ([\d.]+)', text)
    return {
        'rc': proc.returncode, 'wall_s': round(time.monotonic() - t0, 1),
        'crank_logged': int(logged.group(1)) if logged else None,
        'pressure_logged': int(logged.group(3)) if logged else None,
        'sent': int(logged.group(2)) if logged else None,
        'rate_factor': float(rate.group(1)) if rate else 1.0,
        'load_average_1min': round(os.getloadavg()[0], 2),
        'traceback': 'Traceback' in text,
        'last_error': next((line for line in reversed(text.splitlines())
                            if line.startswith('skirt demo:')), ''),
        # What a failed run printed last (a traceback, the node's last words).
        'output_tail': '' if proc.returncode == 0 else text[-3000:],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--runs', type=int, default=20)
    parser.add_argument('--rate-factor', default='auto', help="the demo's --rate-factor")
    parser.add_argument('demo_args', nargs='*', help='more arguments for skirt demo')
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error('--runs must be >= 1')
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            run = one_run(['--rate-factor', args.rate_factor] + args.demo_args,
                          os.path.join(tmp, f'run{k}'))
            runs.append(run)
            print(json.dumps(run), file=sys.stderr, flush=True)
    loads = [r['load_average_1min'] for r in runs]
    print(json.dumps({
        'command': shlex.join([sys.executable] + sys.argv),
        'runs': len(runs), 'passed': sum(r['rc'] == 0 for r in runs),
        'every_input_logged': sum(r['crank_logged'] == r['pressure_logged'] == r['sent']
                                  and r['sent'] is not None for r in runs),
        'tracebacks': sum(r['traceback'] for r in runs),
        'load_average_1min': [min(loads), max(loads)],
        'failures': [r for r in runs if r['rc'] != 0],
    }, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
