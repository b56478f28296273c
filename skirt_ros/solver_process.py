"""
Where the node's Simulation runs: in the worker thread (InlineSolver) or its own process.

At 1000 rpm with 1 deg samples the node takes about 12,000 input callbacks a second.
In one process those callbacks and the solver's Python share one interpreter lock, and
the solver fell behind: 35 % of the steps solved on an idle 2-core machine (issue 16).
ProcessSolver runs the Simulation in a spawned child process (no ROS state inherited)
and steps it one request at a time over a pipe; the node's worker thread waits on the
pipe with its lock released. Both solvers answer a request with the same StepOutcome,
made by the same function (solve_request), so the node behaves the same either way.
"""

from collections import deque, namedtuple
import logging
import multiprocessing
import signal
import time

from skirt_ros.core.results import pack_step_result, unpack_step_result
from skirt_ros.cpu_affinity import NO_CPU, pin_process
from skirt_ros.stepping import follows_a_gap

# result: StepResult or None (error); summary: CycleSummary of a cycle the step closed;
# gap_resumed: the solver restarted afresh before this step; error: '' or one line.
StepOutcome = namedtuple('StepOutcome', 'result summary gap_resumed solver_time_s error')


class SolverProcessError(RuntimeError):
    """The solver process could not start, or ended while stepping."""


def solve_request(simulation, request):
    """
    Step simulation for one StepRequest; restart it afresh after a gap, never one long step.

    A step that follows a gap (request.after_gap) or that does not advance the solver by
    exactly one step_deg would integrate across lost input (issue 16: a 300 deg step ran
    away for good), so the solver resumes from a fresh start (Simulation.resume_after_gap).
    """
    t0 = time.perf_counter()
    gap = follows_a_gap(request, simulation.crank_angle_deg, simulation.config.solver.step_deg)
    try:
        if gap:
            simulation.resume_after_gap()
        result = simulation.step(request.crank_angle_deg, request.cylinder_pressure_pa,
                                 request.speed_rpm)
        # Flagged on the StepResult the simulation keeps, so its cycle knows it too.
        result.pressure_stale = request.pressure_source == 'last_good'
        summary = simulation.pop_cycle_summary()
    except Exception as err:  # noqa: B902 a solver bug must not end the worker
        why = f'{type(err).__name__}: {err}'
        return StepOutcome(None, None, gap, 0.0, f'step at {request.crank_angle_deg:g} deg: {why}')
    return StepOutcome(result, summary, gap, time.perf_counter() - t0, '')


class _Lines(logging.Handler):
    """Keep the messages of warnings logged while a model is built."""

    def __init__(self, lines):
        super().__init__(logging.WARNING)
        self.lines = lines

    def emit(self, record):
        self.lines.append(record.getMessage())


def build_simulation(config):
    """
    Return Simulation.from_config(config) and the warnings its build logged, as lines.

    The node reports them once, in its own log (rosout), instead of a child process's
    stderr as well (a failed or poor load basis, a rebuilt FE compliance).
    """
    from skirt_ros.core.simulation import Simulation
    lines = []
    handler, log = _Lines(lines), logging.getLogger('skirt_ros')
    log.addHandler(handler)
    propagate, log.propagate = log.propagate, False
    try:
        simulation = Simulation.from_config(config)
    finally:
        log.removeHandler(handler)
        log.propagate = propagate
    return simulation, lines


def apply_setting(simulation, name, value):
    """Apply a run-time setting between two steps: 'oil' or 'boundary_friction_coefficient'."""
    getattr(simulation, f'set_{name}')(value)


def pack_outcomes(outcomes, with_film=None):
    """
    Return a batch's StepOutcomes as the solver process sends them (pack_step_result).

    with_film: per outcome, whether its film fields go (None: all). At 6000 rpm the pipe
    carried 7200 steps a second, 20 kB each, for a film sent every 10th step.
    """
    films = with_film if with_film is not None else [True] * len(outcomes)
    return [o._replace(result=pack_step_result(o.result, film)) if o.result is not None
            else o for o, film in zip(outcomes, films)]


def unpack_outcomes(packed):
    """Return the StepOutcomes that pack_outcomes packed, as the node uses them."""
    return [o._replace(result=unpack_step_result(o.result)) if o.result is not None else o
            for o in packed]


def lost_outcomes(requests, why):
    """Return the StepOutcomes of requests a solver could not step: each an error line."""
    return [StepOutcome(None, None, False, 0.0, f'step at {r.crank_angle_deg:g} deg: {why}')
            for r in requests]


class InlineSolver:
    """
    A Simulation stepped in the caller's thread (tests, and `solver_process: false`).

    submit(requests) steps a batch at once; collect() returns the oldest batch's
    StepOutcomes: the interface of ProcessSolver, where the two overlap in time.
    """

    def __init__(self, simulation, model_warnings=()):
        """Step this Simulation; model_warnings: those of its build (build_simulation)."""
        self.simulation = simulation
        self.model_warnings = list(model_warnings)
        self.skirt_description = simulation.skirt_description
        self.basis_failure = simulation.basis_failure
        self.restarts = 0
        self._batches = deque()

    def submit(self, requests, with_film=None):
        """
        Step a batch of StepRequests, in order; collect() returns their outcomes.

        with_film is ProcessSolver's; here no pipe is crossed, so every result keeps it.
        """
        self._batches.append([solve_request(self.simulation, r) for r in requests])

    def ready(self, timeout_s):
        """Tell whether the oldest batch's outcomes are there (always, here)."""
        return bool(self._batches)

    def collect(self):
        """Return the StepOutcomes of the oldest batch submitted."""
        return self._batches.popleft()

    def apply(self, name, value):
        """Apply a setting now: to the batches submitted after this call."""
        apply_setting(self.simulation, name, value)

    def close(self):
        """Nothing to stop."""


def _serve(config, conn, cpu=NO_CPU):
    """Child process: build the Simulation, say ready, then answer requests until 'stop'."""
    # The node handles SIGINT and stops this process through the pipe, after its last step.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if cpu != NO_CPU:
        pin_process({cpu})
    # At the node's own priority: at niceness +5 (session 6) it got 46-50 % of a core
    # beside the node and the engine and solved 55-72 % of the steps at 1000 rpm (30 s
    # trials), against 99 % at 0. Inputs outlast a busy core through the Fast DDS
    # profile's deep port (dds_profile), not through the solver's priority.
    try:
        from skirt_ros.core.compile_kernels import load_kernels
        kernel_load_s = load_kernels()
        t0 = time.perf_counter()
        simulation, model_warnings = build_simulation(config)
        build_s = time.perf_counter() - t0
    except Exception as err:  # noqa: B902 reported to the node, which refuses to start
        conn.send(('failed', f'{type(err).__name__}: {err}'))
        return
    conn.send(('ready', (kernel_load_s, build_s, simulation.skirt_description,
                         simulation.basis_failure, model_warnings)))
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):     # the node is gone (even SIGKILLed): end too
            return
        if message[0] == 'steps':
            conn.send(pack_outcomes([solve_request(simulation, r) for r in message[1]],
                                    message[2]))
        elif message[0] == 'set':
            apply_setting(simulation, message[1], message[2])
        else:
            return


class ProcessSolver:
    """
    A Simulation in its own process, stepped over a pipe; the interface of InlineSolver.

    Batches are sent as they are submitted, so the process steps the next batch while
    the caller hands on the last one. If the process ends (killed, out of memory), a
    new one starts with the settings re-applied and a fresh state (counted in
    restarts); the oldest batch in flight is lost (its steps are errors), the others
    are sent again.
    """

    def __init__(self, config, cpu=NO_CPU):
        """
        Start the process and wait until its Simulation is built (kernels loaded).

        cpu: the CPU the process is pinned to (cpu_affinity; NO_CPU: none).
        """
        self.config = config
        self.cpu = cpu
        self.restarts = 0
        self.kernel_load_s = 0.0
        self.model_build_s = 0.0        # Simulation.from_config: FE compliance, load basis
        self.skirt_description = ''     # the skirt model the process steps, for logs
        self.basis_failure = ''         # why it steps without the load basis ('' if not)
        self.model_warnings = []        # what its build logged (build_simulation)
        self._settings = {}
        self._batches = deque()
        self._context = multiprocessing.get_context('spawn')
        self._start()

    def _start(self):
        self._conn, child_conn = self._context.Pipe()
        self._process = self._context.Process(target=_serve,
                                              args=(self.config, child_conn, self.cpu),
                                              name='skirt_solver_process', daemon=True)
        self._process.start()
        child_conn.close()
        try:
            kind, info = self._conn.recv()
        except (EOFError, OSError):
            kind, info = 'failed', f'exit code {self._process.exitcode}'
        if kind != 'ready':
            self._process.join(1.0)
            raise SolverProcessError(f'the solver process did not start: {info}')
        self.kernel_load_s, self.model_build_s, self.skirt_description, \
            self.basis_failure, self.model_warnings = info
        for name, value in self._settings.items():
            self._conn.send(('set', name, value))
        for requests, with_film in self._batches:
            self._conn.send(('steps', requests, with_film))

    def _send(self, message):
        try:
            self._conn.send(message)
        except OSError:
            pass        # the process is gone: collect() finds out and restarts it

    def submit(self, requests, with_film=None):
        """
        Send a batch of StepRequests to be stepped in order.

        with_film: per request, whether its outcome carries the film fields (None: all);
        the others cross the pipe without them (pack_outcomes).
        """
        self._batches.append((requests, with_film))
        self._send(('steps', requests, with_film))

    def ready(self, timeout_s):
        """Tell whether the oldest batch's outcomes are there, waiting up to timeout_s."""
        return self._conn.poll(timeout_s)   # also true once the process is gone

    def collect(self):
        """Return the StepOutcomes of the oldest batch submitted (waits for them)."""
        try:
            outcomes = self._conn.recv()
            self._batches.popleft()
            return unpack_outcomes(outcomes)
        except (EOFError, OSError) as err:
            self._process.join(1.0)
            code = self._process.exitcode
            lost = self._batches.popleft()[0]
            self.restarts += 1
            self._start()
            return lost_outcomes(lost, f'the solver process ended (exit code {code}, '
                                       f'{type(err).__name__}); a new one starts afresh')

    def apply(self, name, value):
        """Apply a setting before the batches submitted after this call (kept for restarts)."""
        self._settings[name] = value
        self._send(('set', name, value))

    def close(self, timeout_s=5.0):
        """Stop the process after the batches in flight."""
        self._send(('stop',))
        self._process.join(timeout_s)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(1.0)
        self._conn.close()
