"""
A real colcon workspace: this repository under src/, a plain `colcon build`, nodes from install/.

As the README says a user does it: copy the repository to src/skirt_ros, link its
colcon_defaults.yaml into the workspace root, `colcon build` (the venv's colcon and
ROS wheels stand in for /opt/ros), `source install/setup.bash`, run the installed
skirt_node and virtual_engine. Proves: colcon finds and builds both packages; the
installed code, not the source tree, runs; the configuration comes from
install/skirt_ros/share/skirt_ros/config through the ament index; the kernels were
compiled during the build (the node does not announce a compile); the installed
pair solves one cycle exactly as the source tree's Simulation does.
"""

import math
import os
from pathlib import Path
import shlex
import shutil
import subprocess
import sys
import threading
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from skirt_msgs.msg import CycleSummary, SkirtState

from skirt_ros import topics
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config
from skirt_ros.processes import stop_process as stop

REPO = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
GRID = ('grid.n_axial=10', 'grid.n_circumferential=6')
# Not part of the package: the venv, build outputs, logs and caches of this checkout.
NOT_COPIED = shutil.ignore_patterns('.venv', 'build', 'install', 'log', 'out', '.git',
                                    '__pycache__', '*.egg-info', '.pytest_cache', '*.mcap',
                                    '*.rrd', '.cache')


def sourced(workspace, command):
    """Run command (a list) in bash after `source install/setup.bash`, as a user would."""
    line = f'source install/setup.bash && exec {shlex.join(command)}'
    return ['bash', '-c', line]


def user_env():
    """Return the test's environment less the venv's ament prefix: install/ must give it."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'PYTHONPATH',
                        'COLCON_PREFIX_PATH')}
    env['PATH'] = f'{VENV / "bin"}{os.pathsep}{env.get("PATH", "")}'
    env['VIRTUAL_ENV'] = str(VENV)
    return env


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build the workspace once for the module; return its path and colcon's output."""
    colcon = VENV / 'bin' / 'colcon'
    assert colcon.exists(), 'colcon is missing from the venv: make setup (requirements.txt)'
    ws = tmp_path_factory.mktemp('skirt_ws')
    shutil.copytree(REPO, ws / 'src' / 'skirt_ros', ignore=NOT_COPIED, symlinks=True)
    (ws / 'colcon_defaults.yaml').symlink_to(Path('src/skirt_ros/colcon_defaults.yaml'))
    env = user_env()
    # The venv holds the ROS wheels: it is the underlay (/opt/ros/jazzy on a ROS machine).
    env['AMENT_PREFIX_PATH'] = env['CMAKE_PREFIX_PATH'] = str(VENV)
    build = subprocess.run(
        [str(colcon), 'build', '--event-handlers', 'console_cohesion+',
         '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=1800)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    return ws, build.stdout + build.stderr


def test_plain_colcon_build_builds_both_packages(workspace):
    ws, output = workspace
    assert 'Finished <<< skirt_msgs' in output and 'Finished <<< skirt_ros' in output
    assert 'Summary: 2 packages finished' in output
    listed = subprocess.run([str(VENV / 'bin' / 'colcon'), 'list', '--names-only'], cwd=ws,
                            env=user_env(), capture_output=True, text=True, timeout=120)
    assert listed.stdout.split() == ['skirt_msgs', 'skirt_ros']
    assert (ws / 'install' / 'skirt_ros' / 'share' / 'skirt_ros' / 'config' /
            'skirt.yaml').is_file()
    assert 'compiling the solver kernels into the install' in output


def test_installed_code_and_configuration_come_from_install(workspace):
    ws, _ = workspace
    probe = ('import skirt_msgs.msg, skirt_ros; '
             'from skirt_ros.io.config_file import default_config_dir; '
             'from skirt_ros.core.compile_kernels import kernels_cached; '
             'print(skirt_ros.__file__); print(skirt_msgs.msg.__file__); '
             'print(default_config_dir()); print(kernels_cached())')
    run = subprocess.run(sourced(ws, [sys.executable, '-c', probe]), cwd=ws, env=user_env(),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    package, msgs, config, cached = run.stdout.split()
    install = ws / 'install'
    assert Path(package).is_relative_to(install / 'skirt_ros' / 'lib')
    assert Path(msgs).is_relative_to(install / 'skirt_msgs' / 'lib')
    assert Path(config) == install / 'skirt_ros' / 'share' / 'skirt_ros' / 'config'
    assert cached == 'True'     # compiled by the build, for the installed copy


def test_installed_nodes_solve_a_cycle_like_the_source_tree(workspace, ros_context):
    import rclpy
    ws, _ = workspace
    lib = ws / 'install' / 'skirt_ros' / 'lib' / 'skirt_ros'
    params = ws / 'install' / 'skirt_ros' / 'share' / 'skirt_ros' / 'config' / 'skirt.yaml'
    grid = [a for p in GRID for a in ('-p', p.replace('=', ':='))]
    node = rclpy.create_node('workspace_probe', context=ros_context)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    states, cycles = [], []
    node.create_subscription(SkirtState, topics.absolute(topics.STATE), states.append, qos)
    cycle_sub = node.create_subscription(CycleSummary, topics.absolute(topics.CYCLE),
                                         cycles.append, qos)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    log = ws / 'skirt_node.log'
    solver = subprocess.Popen(
        sourced(ws, [str(lib / 'skirt_node'), '--ros-args', '--params-file', str(params),
                     *grid]), cwd=ws, env=user_env(), stdout=open(log, 'w'),
        stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while cycle_sub.get_publisher_count() == 0:
            assert solver.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        engine = subprocess.run(
            sourced(ws, [str(lib / 'virtual_engine'), '--ros-args', '--params-file',
                         str(params), '-p', 'cycles:=1', '-p', 'rate_factor:=0.1',
                         '-p', 'wait_for_subscribers:=1']),
            cwd=ws, env=user_env(), capture_output=True, text=True, timeout=120)
        assert engine.returncode == 0, engine.stdout + engine.stderr
        deadline = time.monotonic() + 60
        while not (cycles and len(states) >= 145) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        rc = stop(solver)
        executor.shutdown()
        node.destroy_node()
    text = log.read_text()
    assert rc == 0, text
    assert f'package configuration: {params.parent}' in text
    assert 'compiling the solver kernels once' not in text
    # The same cycle from the source tree's solver, stepped with the node's inputs.
    config = load_sim_config(overrides=GRID)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    assert [s.crank_angle_deg for s in states] == [5.0 * (k % 144) for k in range(145)]
    sim = Simulation.from_config(config)   # the installed node runs the default elastic model
    for s in states:
        assert s.cylinder_pressure_pa == pytest.approx(model.pressure_pa(s.crank_angle_deg),
                                                       rel=1e-12)
        sim.step(s.crank_angle_deg, s.cylinder_pressure_pa, s.speed_rpm)
    want = sim.pop_cycle_summary()
    assert [c.cycle for c in cycles] == [0]
    for name in ('fmep_pa', 'friction_work_j', 'mean_power_loss_w', 'min_moft_m'):
        got = getattr(cycles[0], name)
        assert math.isfinite(got) and got == pytest.approx(getattr(want, name), rel=1e-9), name
