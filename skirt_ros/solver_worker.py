"""
The solver worker: steps queued requests in its own thread and hands each result on.

The executor thread only validates inputs and queues StepRequests; this thread takes
them in order, in batches of all that are queued, has a solver
(solver_process.InlineSolver or ProcessSolver) step them, and hands each result to the
sinks (a core.sinks.SinkList: the publishers, MCAP, Rerun), stamped with the step's
input stamp. With a solver process, batches are sent ahead (up to
IN_FLIGHT_MAX_STEPS), so the process steps while this thread hands results on.
Run-time settings (oil, boundary friction) are applied between two steps. The solver
never integrates across a gap in the input (solver_process.solve_request).
"""

from collections import deque
import threading

from skirt_ros.solver_process import lost_outcomes

# One hand-over per batch instead of per step: each costs the worker thread the
# interpreter lock, which the input callbacks hold for up to sys.getswitchinterval()
# (5 ms) at a time. Batches of at most a quarter cycle (5 deg steps), at most one cycle
# sent and not yet handed on; the rest waits in the StepQueue, whose cycle skipping
# bounds the lag.
BATCH_MAX_STEPS = 36
IN_FLIGHT_MAX_STEPS = 144


class SolverWorker:
    """Consumes a StepQueue with one solver; hands each step on to sinks (a SinkList)."""

    def __init__(self, solver, step_queue, sinks, on_error):
        """Prepare the thread; start() runs it. solver: InlineSolver or ProcessSolver."""
        self.solver = solver
        self.queue = step_queue
        self.sinks = sinks
        self.on_error = on_error
        self.steps_solved = 0
        self.steps_in_flight = 0    # sent to the solver, not yet handed on
        self.not_converged = 0
        self.last_failure_reason = ''   # of the last step that did not converge (issue 14)
        self.errors = 0
        self.last_error = ''
        self.last_solver_time_s = 0.0
        self.solver_time_s = 0.0        # of every step solved: the solver's pace
        self.last_stamp_ns = 0
        self.cycle_summaries = 0
        self.gaps_resumed = 0
        self.steps_pressure_stale = 0
        self.periodic_residuals = []
        self._settings = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='skirt_solver', daemon=True)

    def start(self):
        """Start stepping."""
        self._thread.start()

    def apply_later(self, name, value):
        """Apply a setting ('oil', 'boundary_friction_coefficient') before the next step."""
        with self._lock:
            self._settings.append((name, value))

    def stop(self, timeout_s=5.0):
        """Stop after the step in progress; True if the thread ended in time."""
        self._stop.set()
        self.queue.close()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _apply_settings(self):
        with self._lock:
            settings, self._settings = self._settings, []
        for name, value in settings:
            self.solver.apply(name, value)

    def _run(self):
        in_flight = deque()    # batches sent to the solver, oldest first
        self.steps_in_flight = 0
        while not self._stop.is_set():
            room = IN_FLIGHT_MAX_STEPS - self.steps_in_flight
            requests = self.queue.get_batch(min(BATCH_MAX_STEPS, room),
                                            timeout_s=0.0 if in_flight else 0.1) if room else []
            if requests:
                in_flight.append(self._submit(requests))
                self.steps_in_flight += len(requests)
            # Hand on every batch that is done; with nothing new sent, wait 1 ms for one.
            wait_s = 0.0 if requests else 0.001
            while in_flight and self.solver.ready(wait_s):
                done = in_flight[0]
                self._collect(done)
                in_flight.popleft()
                self.steps_in_flight -= len(done[0])
                wait_s = 0.0
        while in_flight:
            done = in_flight.popleft()
            self._collect(done)
            self.steps_in_flight -= len(done[0])

    def solve(self, request):
        """Step the solver for one request and hand the result on (tests; not threaded)."""
        self._collect(self._submit([request]))

    def _submit(self, requests):
        """
        Send a batch to the solver; return it as _collect takes it: (requests, films).

        Each step's film is planned here (SinkList.plan_film), so only the steps whose
        film goes out carry it back from a solver process.
        """
        self._apply_settings()
        films = [self.sinks.plan_film() for _ in requests]
        self.solver.submit(requests, films)
        return requests, films

    def _collect(self, batch):
        """Take the outcomes of the oldest batch submitted (_submit's) and hand them on."""
        requests, films = batch
        try:
            outcomes = self.solver.collect()
        except Exception as err:  # noqa: B902 e.g. a solver process that cannot restart
            outcomes = lost_outcomes(requests, f'{type(err).__name__}: {err}')
        for request, outcome, film in zip(requests, outcomes, films):
            self._hand_on(request, outcome, film)

    def _hand_on(self, request, outcome, film):
        """Count one step's outcome and give its result (and cycle summary) to the sinks."""
        self.gaps_resumed += outcome.gap_resumed
        if outcome.error:
            self.errors += 1
            self.last_error = outcome.error
            self.on_error(outcome.error)
            return
        result, summary = outcome.result, outcome.summary
        self.steps_pressure_stale += result.pressure_stale
        self.last_solver_time_s = outcome.solver_time_s
        self.solver_time_s += outcome.solver_time_s
        self.steps_solved += 1
        self.not_converged += not result.converged
        if not result.converged:
            self.last_failure_reason = (f'step at {request.crank_angle_deg:g} deg: '
                                        f'{result.failure_reason}')
        self.last_stamp_ns = request.stamp_ns
        if summary is not None:
            self.cycle_summaries += 1
            self.periodic_residuals = (self.periodic_residuals + [
                summary.periodic_residual])[-10:]
        self.sinks.on_step(result, request.stamp_ns, planned=film)
        if summary is not None:
            self.sinks.on_cycle(summary, request.stamp_ns)
