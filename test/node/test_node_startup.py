"""
Startup, the log and the node's identity, across real processes.

The startup handshake (no input lost at real time), inputs through a stalled receive
thread (the Fast DDS profile), cycle summaries for late joiners,
a partial first cycle, log rotation on restart, /diagnostics and /skirt/status in the
MCAP, two nodes of one name, a step that did not converge, and a stalled subscriber.
"""

import hashlib
import os
from pathlib import Path
import resource
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from skirt_msgs.msg import CycleSummary, FilmField, SkirtState

from skirt_ros import node_status
from skirt_ros.io import mcap_read
from skirt_ros.io.log_files import rotated_name
from skirt_ros.processes import stop_process as stop
from skirt_ros.qos import CYCLE_QOS, OUTPUT_DEPTH, OUTPUT_QOS
from skirt_ros.spun_node import SpunNode

REPO = Path(__file__).resolve().parents[2]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
# A small grid, and a step queue for every step: a loaded machine must not make the node
# skip cycles (the falling-behind policy) in tests that count steps.
GRID = ('grid.n_axial:=12', 'grid.n_circumferential:=8', 'step_queue_size:=2000')
INPUTS = ('/engine/crank_angle', '/engine/cylinder_pressure')


def ros_cmd(module, *params):
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file', CONFIG]
    for p in params:
        cmd += ['-p', p]
    return cmd


def start(module, log_path, *params, preexec_fn=None):
    log = open(log_path, 'w')
    return subprocess.Popen(ros_cmd(module, *params), env=os.environ.copy(), stdout=log,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=preexec_fn)


def stop_cleanly(node, log_path):
    """SIGINT the node; assert it exited with 0, showing its log if not."""
    rc = stop(node)
    assert rc == 0, f'skirt_node exited with {rc}:\n{Path(log_path).read_text()[-4000:]}'


def run_engine(*params, timeout_s=120):
    """Run the virtual engine to its end; it waits for the node's readers (wait_for_node)."""
    engine = subprocess.run(
        ros_cmd('skirt_ros.virtual_engine', *params, 'wait_for_node:=true'),
        env=os.environ.copy(), capture_output=True, text=True, timeout=timeout_s)
    assert engine.returncode == 0, engine.stderr


class Listener(SpunNode):
    """A test node on the module's domain: the node's status and /diagnostics."""

    def __init__(self, context, name='listener'):
        super().__init__(context, name)
        self.status = []
        self.node.create_subscription(DiagnosticStatus,
                                      node_status.STATUS_TOPIC, self.status.append,
                                      node_status.STATUS_QOS)
        self.diags = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)

    def wait_ready(self, proc, timeout_s=60):
        assert self.wait(lambda: self.status and node_status.status_values(
            self.status[-1])['state'] == node_status.READY, timeout_s, proc)

    def solver_diag(self, name='skirt_solver: solver'):
        for status in (self.diags[-1].status if self.diags else ()):
            if status.name == name:
                return status
        return None

    def wait_solved(self, n, proc, timeout_s=60):
        """Wait until the node's /diagnostics say it solved n steps."""
        def solved():
            status = self.solver_diag()
            values = {kv.key: kv.value for kv in status.values} if status else {}
            return values.get('steps_solved') == str(n)
        return self.wait(solved, timeout_s, proc)

    def inputs_received(self):
        """(crank angle, cylinder pressure) samples received, from the last /diagnostics."""
        status = self.solver_diag('skirt_solver: inputs')
        values = {kv.key: kv.value for kv in status.values} if status else {}
        return values.get('crank_angle_received'), values.get('cylinder_pressure_received')


@pytest.fixture
def listener(ros_context):
    p = Listener(ros_context)
    yield p
    p.close()


def topic_counts(path):
    counts = {}
    for m in mcap_read.read_messages(path, None):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


# -- stopping: SIGINT and SIGTERM, torn down in the main thread ------------------------

@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_the_node_in_order_with_its_last_status_in_a_finished_log(
        listener, tmp_path, sig):
    """
    The node, stopped after a cycle, says STOPPING, finishes its log and exits with 0.

    The STOPPING status is published (and logged) by the main thread's teardown while
    the context still lives (stop_signals): with rclpy's signal thread shutting the
    context down first, it was not, and the publish raced the shutdown.
    """
    mcap_path, log_path = tmp_path / 'run.mcap', tmp_path / 'node.log'
    node = start('skirt_ros.skirt_node', log_path, *GRID, f'mcap_path:={mcap_path}')
    try:
        listener.wait_ready(node)
        run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_subscribers:=1')
        assert listener.wait_solved(145, node)
        node.send_signal(sig)
        rc = node.wait(30)
    finally:
        stop(node)
    text = log_path.read_text()
    assert rc == 0 and 'Traceback' not in text and 'Fatal Python' not in text, text
    with mcap_read.LogReader(mcap_path) as log:
        assert log.finished and not log.truncated
        states = [node_status.status_values(m.decode())['state']
                  for m in log.messages([node_status.STATUS_TOPIC])]
        assert sum(1 for _ in log.messages(['/skirt/state'])) == 145
    assert states[0] == node_status.READY and states[-1] == node_status.STOPPING, states


# -- the handshake at real time; restarts rotate the log ----------------------------------

def test_no_input_lost_at_real_time_and_each_restart_keeps_the_previous_log(
        listener, tmp_path):
    """Three node starts on one mcap_path: every log holds all 721 samples of its run."""
    mcap_path = tmp_path / 'run.mcap'
    digests = []
    for run in range(3):
        listener.status.clear()
        node = start('skirt_ros.skirt_node', tmp_path / f'node{run}.log', *GRID,
                     f'mcap_path:={mcap_path}')
        try:
            listener.wait_ready(node)
            run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_subscribers:=1')
            assert listener.wait_solved(145, node)
        finally:
            stop_cleanly(node, tmp_path / f'node{run}.log')
        digests.append(hashlib.sha256(mcap_path.read_bytes()).hexdigest())
        text = (tmp_path / f'node{run}.log').read_text()
        if run:
            assert f'moved to {rotated_name(mcap_path, run)}' in text
    # run 0's log is now run.1.mcap, run 1's run.2.mcap, run 2's run.mcap: byte for byte
    paths = [rotated_name(mcap_path, 1), rotated_name(mcap_path, 2), mcap_path]
    for path, digest in zip(paths, digests):
        assert hashlib.sha256(Path(path).read_bytes()).hexdigest() == digest
        counts = topic_counts(path)
        assert counts['/engine/crank_angle'] == 721, path
        assert counts['/engine/cylinder_pressure'] == 721, path
        assert counts['/skirt/state'] == 145 and counts['/skirt/cycle'] == 1
        assert counts['/diagnostics'] >= 1 and counts[node_status.STATUS_TOPIC] >= 1


def test_log_records_diagnostics_and_status_decodable(listener, tmp_path):
    mcap_path = tmp_path / 'diag.mcap'
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID,
                 f'mcap_path:={mcap_path}', 'diagnostics_period_s:=0.2')
    try:
        listener.wait_ready(node)
        run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_subscribers:=1')
        n = len(listener.diags)
        assert listener.wait(lambda: len(listener.diags) >= n + 3, 30, node)
    finally:
        assert stop(node) == 0
    diags = [m.decode() for m in mcap_read.read_messages(mcap_path, ['/diagnostics'])]
    names = {s.name for s in diags[-1].status}
    assert {'skirt_solver: inputs', 'skirt_solver: solver', 'skirt_solver: warm-up',
            'skirt_solver: logging', 'skirt_solver: identity'} <= names
    inputs = {kv.key: kv.value for s in diags[-1].status if s.name == 'skirt_solver: inputs'
              for kv in s.values}
    assert inputs['crank_angle_received'] == '721'
    status = [m.decode() for m in mcap_read.read_messages(mcap_path,
                                                          [node_status.STATUS_TOPIC])]
    values = node_status.status_values(status[0])
    assert values['state'] == 'ready' and values['mcap_path'] == str(mcap_path)
    # the engine matched both readers, and the engine's exit unmatched them: both logged
    matched = [node_status.status_values(s)['publishers_matched:/engine/crank_angle']
               for s in status]
    assert '1' in matched and matched[-1] in ('0', '1')
    assert node_status.status_values(status[-1])['state'] in ('ready', 'stopping')


def test_a_log_that_cannot_grow_is_said_once_and_the_node_goes_on(listener, tmp_path):
    """
    A file size limit on the node (as a full disk): the log stops, readable; nothing else.

    One error line in the node's log and /diagnostics 'logging' ERROR with the cause,
    every step still solved and published, the file no larger than the limit and read to
    its last complete record. The limit is above the Fast DDS shared-memory segment
    (8 MiB, config/fastdds_profiles.xml), which is a file of the node's too.
    """
    limit = 10 << 20
    mcap_path = tmp_path / 'run.mcap'
    log_path = tmp_path / 'node.log'
    node = start('skirt_ros.skirt_node', log_path, 'elastic.enabled:=false',
                 'step_queue_size:=4000', f'mcap_path:={mcap_path}', 'diagnostics_period_s:=0.2',
                 preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)))
    cycles = 30     # about 0.5 MB of log a cycle: 15 MB
    try:
        listener.wait_ready(node)
        run_engine(f'cycles:={cycles}', 'rate_factor:=1.0', 'block_samples:=72')

        def logging_failed():
            status = listener.solver_diag('skirt_solver: logging')
            return status is not None and status.level == node_status.DiagnosticStatus.ERROR

        assert listener.wait(logging_failed, 60, node)
        assert 'File too large' in listener.solver_diag('skirt_solver: logging').message
        assert listener.wait_solved(144 * cycles + 1, node, 120)
    finally:
        stop_cleanly(node, log_path)
    text = log_path.read_text()
    assert text.count('write failed') == 1, text[-3000:]
    line = next(line for line in text.splitlines() if 'write failed' in line)
    assert 'File too large' in line and 'goes on solving and publishing' in line
    assert 0 < mcap_path.stat().st_size <= limit
    (warning,) = mcap_read.unfinished_warnings(mcap_path)
    read = sum(1 for _ in mcap_read.read_messages(mcap_path))
    assert read > 0 and f'{read} messages' in warning and f'{read} messages in it' in line


def test_a_split_log_is_finished_pieces_that_read_as_the_run(listener, tmp_path):
    """mcap_split_size_mb: each piece finished and named; the directory reads as the whole run."""
    run_dir = tmp_path / 'log'
    run_dir.mkdir()
    mcap_path = run_dir / 'run.mcap'
    log_path = tmp_path / 'node.log'
    node = start('skirt_ros.skirt_node', log_path, 'elastic.enabled:=false',
                 'step_queue_size:=2000', f'mcap_path:={mcap_path}', 'mcap_split_size_mb:=0.3',
                 'diagnostics_period_s:=0.2')
    try:
        listener.wait_ready(node)
        run_engine('cycles:=3', 'rate_factor:=1.0', 'block_samples:=72')
        assert listener.wait_solved(433, node)
    finally:
        stop_cleanly(node, log_path)
    pieces = mcap_read.log_files(run_dir)
    assert len(pieces) >= 3 and pieces[-1] == mcap_path
    text = log_path.read_text()
    for piece in pieces[:-1]:
        assert f'finished as {piece};' in text
        assert piece.stat().st_size < 300_000 + (2 << 20)    # the size, and a chunk at most
    for piece in pieces:
        assert mcap_read.unfinished_warnings(piece) == []     # each one finished
        assert '/skirt/state' in mcap_read.read_topics(piece)  # and whole on its own
    states = [m.decode() for m in mcap_read.read_messages(run_dir, ['/skirt/state'])]
    assert [s.crank_angle_deg for s in states] == [5.0 * (k % 144) for k in range(433)]
    counts = topic_counts(run_dir)
    assert counts['/engine/crank_pressure_block'] == 31 and counts['/skirt/cycle'] == 3


# -- the input transport: a receive thread held off the CPU -------------------------------

def test_node_held_off_the_cpu_while_the_engine_publishes_keeps_every_input(
        listener, tmp_path):
    """
    SIGSTOP the node for 2 s while 1 deg samples of 1000 rpm arrive at rate factor 0.25.

    That is 6000 samples queued in the node's shared-memory port: beyond Fast DDS's
    default of 512 (dropped there, best effort) and within the packaged profile's 16384
    (config/fastdds_profiles.xml). And 2 s is beyond Fast DDS's default health check of
    1 s, after which the writer marks a port whose reader does not move as broken and
    the reader, once it runs again, replaces it by an empty one, so the whole backlog is
    lost (CI stop 23: 1587 of 3601 samples a topic lost to a 1 s stall); within the
    profile's 5 s. At a quarter of the 1000 rpm rate the node drains the backlog
    quickly even on a loaded machine.
    """
    import signal
    mcap_path = tmp_path / 'stall.mcap'
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID,
                 'elastic.enabled:=false', 'input_queue_size:=20000',
                 f'mcap_path:={mcap_path}')
    engine = None
    try:
        listener.wait_ready(node)
        engine = subprocess.Popen(
            ros_cmd('skirt_ros.virtual_engine', 'cycles:=10', 'rate_factor:=0.25',
                    'wait_for_subscribers:=1', 'wait_for_node:=true'),
            env=os.environ.copy(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            text=True)
        for line in engine.stderr:     # rclpy logs to stderr
            if 'publishing at' in line:
                break
        os.kill(node.pid, signal.SIGSTOP)
        time.sleep(2.0)
        os.kill(node.pid, signal.SIGCONT)
        # The 10 cycles last 4.8 s: the stall was inside the publishing.
        assert engine.poll() is None
        threading.Thread(target=engine.stderr.read, daemon=True).start()
        assert engine.wait(60) == 0
        assert listener.wait(lambda: listener.inputs_received() == ('7201', '7201'), 60,
                             node), listener.inputs_received()
    finally:
        if engine is not None and engine.poll() is None:
            stop(engine)
        os.kill(node.pid, signal.SIGCONT)
        assert stop(node) == 0
    assert 'fastdds_profiles.xml' in (tmp_path / 'node.log').read_text()
    counts = topic_counts(mcap_path)
    assert counts['/engine/crank_angle'] == 7201
    assert counts['/engine/cylinder_pressure'] == 7201


# -- cycle summaries: late joiners and partial cycles ------------------------------------

def test_partial_first_cycle_is_flagged_and_reaches_a_late_joiner(listener, ros_context,
                                                                  tmp_path):
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID)
    try:
        listener.wait_ready(node)
        # from 360 deg: cycle 0 has the 72 steps from 360 to 715 deg; cycle 1 is whole
        run_engine('cycles:=2', 'rate_factor:=1.0', 'start_angle_deg:=360.0',
                   'wait_for_subscribers:=1')
        assert listener.wait_solved(289, node)
        # subscribed after both summaries were published: transient local delivers them
        late = []
        listener.node.create_subscription(CycleSummary, '/skirt/cycle', late.append,
                                          CYCLE_QOS)
        assert listener.wait(lambda: len(late) >= 2, 20, node)
    finally:
        stop(node)
    assert [(c.cycle, c.n_steps, c.complete) for c in late] == [(0, 72, False),
                                                                (1, 144, True)]


# -- identity ------------------------------------------------------------------------------

def test_a_second_node_of_the_same_name_is_warned_about(listener, tmp_path):
    first = start('skirt_ros.skirt_node', tmp_path / 'a.log', *GRID)
    second = None
    try:
        listener.wait_ready(first)
        second = start('skirt_ros.skirt_node', tmp_path / 'b.log', *GRID)

        def warned():
            return all('other node(s) named /skirt_solver' in (tmp_path / f).read_text()
                       for f in ('a.log', 'b.log'))
        assert listener.wait(warned, 60, second)

        def identity_warn():
            statuses = [s for s in (listener.diags[-1].status if listener.diags else ())
                        if s.name == 'skirt_solver: identity']
            return (statuses and statuses[0].level == DiagnosticStatus.WARN
                    and 'other node' in statuses[0].message)
        assert listener.wait(identity_warn, 10)
    finally:
        stop(first)
        if second is not None:
            stop(second)


# -- a step that did not converge ----------------------------------------------------------

def test_unconverged_step_is_published_flagged_without_film_and_diagnostics_error(
        listener, ros_context, tmp_path):
    states, films = [], []
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    listener.node.create_subscription(SkirtState, '/skirt/state', states.append, deep)
    listener.node.create_subscription(FilmField, '/skirt/film', films.append, deep)
    # one coupled iteration with tolerances no step meets: no step converges
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID,
                 'solver.max_iterations:=1', 'solver.pressure_tolerance:=1e-12',
                 'solver.eccentricity_tolerance:=1e-12', 'diagnostics_period_s:=0.2')
    try:
        listener.wait_ready(node)
        run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_subscribers:=1')
        assert listener.wait(lambda: len(states) >= 145, 60, node)

        def errors():
            # each period reports the steps that did not converge in it
            return [s for d in listener.diags for s in d.status
                    if s.name == 'skirt_solver: solver' and s.level == DiagnosticStatus.ERROR
                    and 'not converged' in s.message]
        assert listener.wait(errors, 10, node)
        assert listener.wait(lambda: {kv.key: kv.value for kv in listener.solver_diag().values}[
            'not_converged'] == '145', 10, node)
        diag = listener.solver_diag()
    finally:
        stop(node)
    assert len(states) == 145 and not any(s.converged for s in states)
    assert films == []
    values = {kv.key: kv.value for kv in diag.values}
    assert values['not_converged'] == '145' and values['films_withheld'] == '145'
    assert 'step at' in values['last_failure']


# -- a subscriber that stalls --------------------------------------------------------------

def test_subscriber_with_output_depth_keeps_every_state_through_a_stall(ros_context,
                                                                        listener, tmp_path):
    """
    Two subscribers stall on their first state until the node has published a whole cycle.

    With OUTPUT_QOS (depth 200) every one of the 145 states is kept; with rclpy's
    default depth 10 the reader keeps its 10 newest untaken ones, whatever the writer.
    """
    import rclpy
    assert OUTPUT_DEPTH > 145
    counter = []
    listener.node.create_subscription(SkirtState, '/skirt/state', counter.append,
                                      QoSProfile(depth=1000,
                                                 reliability=ReliabilityPolicy.RELIABLE))
    stalled = {}
    nodes = []
    for name, qos in (('deep', OUTPUT_QOS), ('default', 10)):
        got = stalled[name] = []

        def on_state(msg, got=got):
            got.append(msg.crank_angle_deg)
            if len(got) == 1:   # stall until the whole cycle is out
                end = time.monotonic() + 60
                while len(counter) < 145 and time.monotonic() < end:
                    time.sleep(0.01)
                time.sleep(0.5)
        n = rclpy.create_node(f'stalled_{name}', context=ros_context)
        n.create_subscription(SkirtState, '/skirt/state', on_state, qos)
        ex = SingleThreadedExecutor(context=ros_context)
        ex.add_node(n)
        threading.Thread(target=ex.spin, daemon=True).start()
        nodes.append((n, ex))
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID)
    try:
        listener.wait_ready(node)
        # the three readers match the node's state writer before the engine starts
        assert listener.wait(lambda: all(n.count_publishers('/skirt/state') for n, _ in nodes),
                             20, node)
        time.sleep(1.0)
        run_engine('cycles:=1', 'rate_factor:=1.0', 'wait_for_subscribers:=1')
        assert listener.wait(lambda: len(counter) >= 145, 60, node)
        assert listener.wait(lambda: len(stalled['deep']) >= 145, 20, node)
        time.sleep(1.0)
    finally:
        stop(node)
        for n, ex in nodes:
            ex.shutdown()
            n.destroy_node()
    assert stalled['deep'] == [5.0 * k for k in range(144)] + [0.0]
    assert len(stalled['default']) <= 1 + 10 + 2 < 145
