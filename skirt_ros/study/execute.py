"""
Run the cases of a study: in this process, on a local process pool, or on Dask.

run_case is the unit of work (a plain function of a Case, so any executor can ship
it); run_cases looks every case up in the cache first, runs the others on the
chosen backend, stores each result as it arrives and reports progress. A StudyPool
started for the cases also draws the study's figures (plots.FigureJobs).
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
import multiprocessing
import os
import sys
import time

import numpy as np

from skirt_ros.core.config import ConfigError
from skirt_ros.core.results import STATE_SCALAR_NAMES
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.sinks import Sink, SinkList
from skirt_ros.study.progress import CaseProgress

# Per-step series of the last cycle: every SkirtState scalar, plus the skirt's normal
# load (hydrodynamic + contact, the W of the Stribeck number and friction coefficient).
SERIES_NAMES = STATE_SCALAR_NAMES + ('normal_load_n',)
# Film fields kept per step of the last cycle when a case asks for them.
FIELD_NAMES = ('film_thickness_m', 'fill_fraction')
POLL_S = 0.2


class StudyError(RuntimeError):
    """Some cases of a study failed; the message names each one and its error."""


class SchedulerError(ValueError):
    """The Dask scheduler given with --scheduler cannot be reached."""


@dataclass
class CaseResult:
    """What a study keeps of one run: cycle summaries, last-cycle series and fields."""

    key: str
    label: str
    converged: bool
    cycles: list
    series: dict
    fields: dict = None
    wall_s: float = 0.0
    from_cache: bool = False
    # Why the run failed ('' if it did not): the stepper found no physical state (issue 14).
    failure_reason: str = ''

    @property
    def summary(self):
        """Return the last cycle's summary, a dict of CycleSummary fields."""
        return self.cycles[-1]


class LastCycleRecorder(Sink):
    """
    A study's sink: the per-step series (and film fields) of the latest closed cycle.

    Series: every SkirtState scalar and normal_load_n (hydrodynamic + contact load on
    the grid); fields: FIELD_NAMES per step, when keep_fields.
    """

    def __init__(self, grid, keep_fields=False):
        """Record on grid (for the normal load); keep_fields also keeps FIELD_NAMES."""
        self.grid = grid
        self.keep_fields = keep_fields
        self._current, self._last = [], []
        self._coordinates = None

    def on_step(self, result, stamp_ns=None, film=True):
        """Keep the step's scalars, normal load and (keep_fields) fields."""
        row = [float(getattr(result, name)) for name in STATE_SCALAR_NAMES]
        row.append(self.grid.integrate(result.hydrodynamic_pressure_pa
                                       + result.contact_pressure_pa))
        fields = None
        if self.keep_fields:
            fields = [getattr(result, name) for name in FIELD_NAMES]
            self._coordinates = (result.axial_position_m, result.theta_rad)
        self._current.append((row, fields))

    def on_cycle(self, summary, stamp_ns=None):
        """Make the cycle in progress the last cycle."""
        self._last, self._current = self._current, []

    def series(self):
        """Return {name: per-step array of the last cycle} for SERIES_NAMES."""
        rows = np.array([row for row, _ in self._last], dtype=float).reshape(
            len(self._last), len(SERIES_NAMES))
        return {name: rows[:, k].copy() for k, name in enumerate(SERIES_NAMES)}

    def fields(self):
        """Return {name: (steps, n_axial, n_circ) array} and the grid; None if not kept."""
        if not self.keep_fields:
            return None
        out = {name: np.stack([f[k] for _, f in self._last])
               for k, name in enumerate(FIELD_NAMES)}
        axial, theta = self._coordinates
        out['axial_position_m'] = np.asarray(axial, dtype=float)
        out['theta_rad'] = np.asarray(theta, dtype=float)
        return out


def run_case(case):
    """Run one case from a fresh Simulation, exactly as `skirt sim` does; return its result."""
    t0 = time.perf_counter()
    config = case.config()
    sim = Simulation.from_config(config)
    recorder = LastCycleRecorder(sim.grid, case.keep_fields)
    run = run_cycles(config, case.pressure_source(config), cycles=case.cycles,
                     until_periodic=case.until_periodic, simulation=sim,
                     sinks=SinkList([recorder]))
    return CaseResult(key=case.key(), label=case.label, converged=run.converged,
                      cycles=[asdict(c) for c in run.cycles], series=recorder.series(),
                      fields=recorder.fields(), wall_s=time.perf_counter() - t0,
                      failure_reason=run.failure_reason)


def default_jobs():
    """Return the number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _run_serial(cases):
    from threadpoolctl import threadpool_limits
    for index, case in enumerate(cases):
        try:
            with threadpool_limits(limits=1):   # as in a pool worker (_one_blas_thread)
                result = run_case(case)
            yield index, result, None
        except Exception as err:  # noqa: B902 - reported per case, the others go on
            yield index, None, err


def _poll(futures, progress):
    """Yield (index, result, error) as futures finish, refreshing the progress bar."""
    pending = dict(futures)
    while pending:
        done = [f for f in pending if f.done()]
        if not done:
            progress.refresh()
            time.sleep(POLL_S)
            continue
        for future in done:
            index = pending.pop(future)
            try:
                yield index, future.result(), None
            except Exception as err:  # noqa: B902 - reported per case, the others go on
                yield index, None, err


def _one_blas_thread():
    """Pool worker initialiser: BLAS on one thread, the parallelism is over cases."""
    from threadpoolctl import threadpool_limits
    threadpool_limits(limits=1)


class StudyPool:
    """
    A local process pool of jobs workers for a study's cases and then its figures.

    Started on first use; one pool for both, so the figures do not pay a second
    start-up (docs/STUDY.md, "How long it takes here").
    """

    def __init__(self, jobs):
        """Keep jobs workers in mind; no process starts yet."""
        self.jobs = jobs
        self._executor = None

    def submit(self, fn, *args):
        """Run fn(*args) on a worker (starting the pool if needed); return its future."""
        if self._executor is None:
            # forkserver: workers fork from a clean, single-threaded server that has
            # already imported the solver, so they start fast and never inherit the
            # caller's threads.
            context = multiprocessing.get_context('forkserver')
            context.set_forkserver_preload(['skirt_ros.study.execute'])
            self._executor = ProcessPoolExecutor(max_workers=self.jobs, mp_context=context,
                                                 initializer=_one_blas_thread)
        return self._executor.submit(fn, *args)

    def stop(self):
        """Drop the queued work and end the running work (Ctrl-C, or a failure)."""
        if self._executor is not None:
            _stop(self._executor)
            self._executor = None

    def close(self):
        """Wait for the workers to finish and end them."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None


def _run_pool(cases, pool, progress):
    try:
        futures = {pool.submit(run_case, case): i for i, case in enumerate(cases)}
        yield from _poll(futures, progress)
    except BaseException:
        pool.stop()
        raise


def _stop(pool):
    """Drop the queued cases and end the running ones (Ctrl-C, or the caller gave up)."""
    # ProcessPoolExecutor has no public way to end running work before Python 3.14.
    processes = list((getattr(pool, '_processes', None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def connect(address, timeout_s=10.0):
    """Return a distributed.Client of the scheduler at address; SchedulerError if not."""
    from distributed import Client
    try:
        return Client(address, timeout=f'{timeout_s}s', set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise SchedulerError(f'--scheduler {address}: cannot connect to a Dask scheduler '
                             f'({err})') from None


def _run_dask(cases, address, progress):
    client = connect(address)
    try:
        futures = {}
        for i, case in enumerate(cases):
            futures[client.submit(run_case, case, key=f'skirt-case-{case.key()}',
                                  pure=False)] = i
        yield from _poll(futures, progress)
    finally:
        client.close()


def run_cases(cases, *, jobs=1, scheduler=None, cache=None, progress=None, pool=None,
              keep_failed=False):
    """
    Return the CaseResult of every case, in order, computing only the cache misses.

    jobs = 1 runs in this process, jobs > 1 on a local process pool (pool, a
    StudyPool the caller keeps for its figures, or one of this call's own), and a
    scheduler address on that Dask cluster. A result is cached as soon as it
    arrives, so an interrupted study resumes. Raises StudyError after the others
    finished if any case failed. keep_failed returns a run whose solver failed
    (its failure_reason set, never cached) instead, for a study that reports such
    runs as not physical (sensitivity); an exception in a case still fails.
    """
    progress = progress or CaseProgress(len(cases), 'study', enabled=False)
    results = [None] * len(cases)
    todo = []
    for index, case in enumerate(cases):
        hit = cache.load(case) if cache is not None else None
        if hit is not None:
            results[index] = hit
            progress.done(case.label, cached=True)
        else:
            todo.append(index)
    missing = [cases[i] for i in todo]
    own_pool = None
    if not missing:
        backend = iter(())
    elif scheduler:
        backend = _run_dask(missing, scheduler, progress)
    elif jobs > 1 and len(missing) > 1:
        if pool is None:
            pool = own_pool = StudyPool(min(jobs, len(missing)))
        backend = _run_pool(missing, pool, progress)
    else:
        backend = _run_serial(missing)
    try:
        failures = _collect(backend, missing, todo, results, cache, progress, keep_failed)
    finally:
        if own_pool is not None:
            own_pool.close()
    progress.close()
    if failures:
        raise StudyError(f'{len(failures)} of {len(cases)} cases failed: '
                         + _grouped(failures))
    return results


def _grouped(failures):
    """
    Return (label, why) failures as one text, each reason once with all its cases' labels.

    A configuration every case shares fails them all alike (e.g. too many load modes).
    """
    labels = {}
    for label, why in failures:
        labels.setdefault(why, []).append(label)
    return '; '.join(f'{", ".join(names)}: {why}' for why, names in labels.items())


def _collect(backend, missing, todo, results, cache, progress, keep_failed=False):
    """Store each result the backend yields in results (and the cache); return the failures."""
    failures = []
    for k, result, error in backend:
        case = missing[k]
        if error is not None:
            # A bad value is the user's, named as every command names it; others are bugs.
            why = str(error) if isinstance(error, ConfigError) else \
                f'{type(error).__name__}: {error}'
            failures.append((case.label, why))
            progress.done(case.label, failed=True)
            continue
        if result.failure_reason:   # the solver failed clearly: reported, never cached
            progress.done(case.label, failed=True)
            if keep_failed:
                sys.stderr.write(f'{case.label}: solver failed: {result.failure_reason} '
                                 '(kept, not physical)\n')
                results[todo[k]] = result
            else:
                failures.append((case.label, f'solver failed: {result.failure_reason}'))
            continue
        if result.key != case.key():
            # The worker hashed other code (a Dask worker with another skirt_ros): its
            # result is used but not cached under this solver's key.
            sys.stderr.write(f'{case.label}: the worker ran another solver version '
                             f'(key {result.key[:12]}, here {case.key()[:12]}); not cached\n')
        elif cache is not None:
            cache.store(case, result)
        results[todo[k]] = result
        progress.done(case.label)
    return failures
