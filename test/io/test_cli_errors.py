"""
Bad command-line input: one clear line naming the option or file, exit code 2, no traceback.

Each case runs the real command in a subprocess (the `skirt` CLI, skirt_node and
virtual_engine), so what is checked is what a user sees.
"""

import json
import math
import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
SMALL = ('--set', 'grid.n_axial=8', '--set', 'grid.n_circumferential=5',
         '--set', 'solver.step_deg=10', '--set', 'solver.substeps=1',
         '--set', 'solver.firing_window_deg=[]')


def skirt(*args):
    return [sys.executable, '-m', 'skirt_ros.cli.main', *args]


def node(module, *args):
    return [sys.executable, '-m', f'skirt_ros.{module}', *args]


def run(cmd, timeout_s=120):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                          env=os.environ.copy(), stdin=subprocess.DEVNULL)


def error_lines(out):
    return [line for line in out.stderr.splitlines() if line.strip()]


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp('cli')
    binary = root / 'binary.csv'
    binary.write_bytes(bytes(range(256)) * 8)
    nul = root / 'nul.csv'
    nul.write_bytes(b'0,1e5\n\x00\x00,2e5\n')
    angles = [5.0 * k for k in range(144)]
    peak_bar = [1.0 + 79.0 * math.exp(-((a - 370.0) / 30.0) ** 2) for a in angles]
    bar = root / 'bar.csv'
    bar.write_text('crank_angle_deg,pressure_bar\n'
                   + ''.join(f'{a},{p}\n' for a, p in zip(angles, peak_bar)))
    rad = root / 'rad.csv'
    rad.write_text(''.join(f'{math.radians(a)},{p * 1e5}\n' for a, p in zip(angles, peak_bar)))
    plain = root / 'plain_file'
    plain.write_text('not a directory\n')
    log = root / 'inputs.mcap'
    log.write_bytes(b'')
    return {'root': root, 'binary': binary, 'nul': nul, 'bar': bar, 'rad': rad,
            'plain': plain, 'log': log}


REFUSED = [
    # (command, text the one line must hold)
    (lambda f: skirt('demo', '--rate-factor', 'abc'), '--rate-factor'),
    (lambda f: skirt('demo', '--rate-factor', '0'), 'must be auto or a number in (0, 1000]'),
    (lambda f: skirt('demo', '--rate-factor', '-1'), 'must be auto or a number in (0, 1000]'),
    (lambda f: skirt('demo', '--cycles', '0'), '--cycles'),
    (lambda f: skirt('demo', '--out', str(f['plain'] / 'demo')), '--out'),
    (lambda f: skirt('sim', '--cycles', '0'), "--cycles: '0': must be an integer >= 1"),
    (lambda f: skirt('sim', '--cycles', '-1'), "--cycles: '-1': must be an integer >= 1"),
    (lambda f: skirt('sim', '--cycles', '1', '--pressure-trace', str(f['binary'])),
     'binary.csv'),
    (lambda f: skirt('sim', '--cycles', '1', '--pressure-trace', str(f['nul'])), 'nul.csv'),
    (lambda f: skirt('sim', '--input', str(f['log']), '--cycles', '2'), '--cycles'),
    (lambda f: skirt('sim', '--input', str(f['log']), '--pressure-trace', str(f['bar'])),
     '--pressure-trace'),
    (lambda f: skirt('bench', '--cycles', '0'), "--cycles: '0': must be an integer >= 1"),
    (lambda f: skirt('bench', '--warmup-cycles', '-1'),
     "--warmup-cycles: '-1': must be an integer >= 0"),
    (lambda f: skirt('convergence', '--jobs', '0'), "--jobs: '0': must be an integer >= 1"),
    (lambda f: skirt('convergence', '--grid-factors', '0.5,abc'),
     "--grid-factors '0.5,abc': 'abc' is not a number > 0"),
    (lambda f: skirt('convergence', '--substeps', '1.5'),
     "--substeps '1.5': '1.5' is not an integer >= 1"),
    (lambda f: skirt('convergence', '--studies', 'tolerance', '--pressure-tolerances', '2'),
     'solver.pressure_tolerance = 2.0: must be in (0, 1)'),
    (lambda f: skirt('convergence', '--studies', 'grid,nothing'),
     "--studies 'grid,nothing': 'nothing' is not one of grid, circumferential, time, tolerance"),
    # Refused before the run, so that the run is not lost to an output it cannot write.
    (lambda f: skirt('sim', '--rigid', '--rerun', 'save', '--rerun-target',
                     str(f['plain'] / 'x.rrd')), '--rerun-target'),
    (lambda f: skirt('sim', '--input', str(f['log']), '--mcap', str(f['plain'] / 'x.mcap')),
     '--mcap'),
    (lambda f: skirt('sim', '--rerun-target', 'x.rrd'), '--rerun-target needs --rerun'),
    (lambda f: skirt('sim', '--json', str(f['plain'] / 'x.json')), '--json'),
    (lambda f: skirt('sim', '--mcap', 'out.mcap'), '--mcap needs --input'),
    (lambda f: node('skirt_node', '--params-file', '/nonexistent.yaml'),
     "unexpected argument '--params-file'"),
    (lambda f: node('skirt_node', '--ros-args', '--params-file', '/nonexistent.yaml'),
     '/nonexistent.yaml: configuration file not found'),
    (lambda f: node('skirt_node', '--ros-args', '-p', 'elastic.load_basis_speeds_rpm:=[abc]'),
     'elastic.load_basis_speeds_rpm = [abc]: must be a list of finite numbers'),
    (lambda f: node('skirt_node', '--ros-args', '-p', 'solver_cpu:=-2'),
     'solver_cpu out of range. Min: -1, Max: 4095'),
    (lambda f: node('skirt_node', '--ros-args', '-p', 'solver_cpu:=4095'),
     'solver_cpu = 4095: must be -1 or one of the CPUs this node may use'),
    (lambda f: node('skirt_node', '--ros-args', '-p', 'solver_cpu:=0', '-p',
                    'solver_process:=false'), 'solver_cpu = 0: needs solver_process = true'),
    (lambda f: node('virtual_engine', '--ros-args', '-p', 'rate_factor:=0'),
     'rate_factor = 0.0: must be in (0, 1000]'),
    (lambda f: node('virtual_engine', '--ros-args', '--params-file', str(f['binary'])),
     'binary.csv'),
    (lambda f: node('virtual_engine', '--ros-args', '--params-file', CONFIG, '-p',
                    f'pressure_trace_path:={f["binary"]}'), 'binary.csv'),
]


@pytest.mark.parametrize('case', range(len(REFUSED)))
def test_bad_input_is_one_line_exit_2_no_traceback(case, files, ros_domain_id):
    make_cmd, text = REFUSED[case]
    out = run(make_cmd(files))
    lines = error_lines(out)
    assert 'Traceback' not in out.stderr + out.stdout
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1, lines
    assert text in lines[0]


@pytest.mark.parametrize('name, text', [('missing', 'no such file'),
                                        ('plain', 'not an MCAP file'),
                                        ('outputs', 'no input topics')])
def test_sim_input_without_inputs_is_told_before_the_run(name, text, files):
    """The one line, and no model line or table on stdout: nothing was run."""
    if name == 'outputs':   # a log of outputs only: no crank, pressure or block topic
        from skirt_msgs.msg import SkirtState
        from rclpy.qos import QoSProfile
        from skirt_ros.io.mcap_log import McapLogger
        path = files['root'] / 'outputs.mcap'
        log = McapLogger(path)
        log.register('/skirt/state', SkirtState, QoSProfile(depth=10))
        log.write('/skirt/state', SkirtState(), 1)
        log.close()
    else:
        path = files['root'] / 'none.mcap' if name == 'missing' else files['plain']
    out = run(skirt('sim', '--input', str(path), *SMALL))
    assert 'Traceback' not in out.stderr + out.stdout
    assert out.returncode == 2 and out.stdout == ''
    (line,) = error_lines(out)
    assert line.startswith(f'skirt sim: --input {path}: ') and text in line


@pytest.mark.parametrize('where', ['missing_dir', 'a_directory', 'under_a_file'])
def test_node_refuses_an_mcap_path_it_cannot_write(where, files, ros_domain_id):
    path = {'missing_dir': files['root'] / 'no' / 'such' / 'x.mcap',
            'a_directory': files['root'],
            'under_a_file': files['plain'] / 'x.mcap'}[where]
    out = run(node('skirt_node', '--ros-args', '--params-file', CONFIG,
                   '-p', f'mcap_path:={path}'))
    lines = error_lines(out)
    assert 'Traceback' not in out.stderr + out.stdout
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1, lines
    assert lines[0].startswith('skirt_node: mcap_path = ') and str(path) in lines[0]


@pytest.mark.parametrize('trace, text', [('bar', 'must be in Pa'), ('rad', 'not rad')])
def test_trace_in_implausible_units_is_warned_about(trace, text, files):
    out = run(skirt('sim', '--cycles', '1', '--quiet', '--pressure-trace',
                    str(files[trace]), *SMALL))
    assert out.returncode == 0, out.stderr
    warnings = [line for line in error_lines(out) if 'warning' in line]
    assert len(warnings) == 1 and text in warnings[0] and f'{trace}.csv' in warnings[0]


def test_json_dash_writes_the_results_to_stdout(files):
    out = run(skirt('sim', '--cycles', '1', '--quiet', '--json', '-', *SMALL))
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data['cycles']) == 1
    assert 'fmep_pa' in out.stderr     # the table went to stderr
    assert not (Path.cwd() / '-').exists()
