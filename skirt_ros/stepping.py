"""
Crank-step scheduling for the live solver: pure logic, no ROS.

`CrankStepper` turns crank-angle and cylinder-pressure samples into
`StepRequest`s, one each time the crank angle reaches the next multiple of
`step_deg` (wrapping at 720 deg). Its stamp is interpolated between the two
crank samples that bracket the step angle, and its pressure between the two
pressure samples that bracket that stamp; a step waits for its pressure, for
at most `pressure_timeout_s` of crank-stream time (a gap in the crank stream does
not count: the node takes the two topics in separate callbacks, in either order).

Bad input (the policy per case; each case counts under its reason):

- ``non_finite``: NaN or inf angle, speed, pressure or stamp: sample dropped.
- ``negative_pressure``: absolute pressure below 0 Pa: sample dropped.
- ``angle_out_of_range``: angle outside [0, 720) deg: sample dropped.
- ``zero_stamp``: header stamp 0: sample dropped.
- ``stamp_out_of_order``: stamp not later than the previous accepted sample of
  the same topic: sample dropped.
- ``pressure_too_high``: pressure above `max_pressure_pa`: sample dropped.
- ``angle_backwards`` / ``angle_jump``: the angle went back, or forward by
  more than `max_angle_jump_deg`: sample dropped.
- ``time_gap``: the sample comes later after the previous one than the engine
  needs for `max_angle_jump_deg` at the last good speed (or at `min_speed_rpm`
  before the first speed), so the angle cannot tell how far the crank turned
  meanwhile (a producer that stalled or restarted): sample dropped.
- Two consecutive samples that agree with each other but not with the last
  good one (backwards, jump or time gap) re-synchronize the stepper; steps
  across the gap are not made and count as ``steps_skipped``, and the first step
  after it says ``after_gap`` (the solver restarts its time integration there).
  A sample stamped before the last good one never re-synchronizes: the stepper
  does not go back in time (a clock stepped back resumes once its stamps pass
  the last good one).
- ``speed_absurd``: speed (from the message, or derived from the angle rate
  when the message says <= 0) outside [min_speed_rpm, max_speed_rpm]: the step
  uses the last good speed, or is skipped when there is none.
- ``pressure_timeout``: no pressure sample within `pressure_timeout_s` of the
  step's stamp (none arrived since, or the samples around it are further apart
  than that): the step uses the last good pressure from before the gap, or is
  skipped when no pressure ever arrived. Such a step says ``pressure_source =
  'last_good'`` (SkirtState.pressure_stale).

`add_block` takes a block of samples (skirt_msgs/CrankPressureBlock) through the
same policy, sample by sample.
"""

from collections import Counter, deque, namedtuple
from dataclasses import dataclass
import math
import threading
import time

FULL_CYCLE_DEG = 720.0
# What happens on each bad input, as the node's warnings say it.
POLICY = {
    'non_finite': 'NaN or inf value: sample dropped',
    'negative_pressure': 'negative absolute pressure: sample dropped',
    'pressure_too_high': 'cylinder pressure above max_pressure_pa: sample dropped',
    'angle_out_of_range': 'crank angle outside [0, 720) deg: sample dropped',
    'zero_stamp': 'header stamp is zero: sample dropped',
    'stamp_out_of_order': 'stamp not after the previous sample: sample dropped',
    'angle_backwards': 'crank angle went backwards: sample dropped (re-synchronizes if the '
                       'next sample follows it)',
    'angle_jump': 'crank angle jumped forward: sample dropped (re-synchronizes if the next '
                  'sample follows it)',
    'time_gap': 'crank samples stopped for longer than max_angle_jump_deg takes: sample '
                'dropped (re-synchronizes if the next sample follows it; the solver restarts '
                'after the gap)',
    'speed_absurd': 'engine speed out of range: step uses the last good speed',
    'pressure_timeout': 'no cylinder pressure within the timeout: step uses the last good '
                        'pressure',
    'block_lengths': 'crank-pressure block with arrays of different lengths: block dropped',
    'malformed': 'message that cannot be deserialized: dropped',
}
REJECT_REASONS = tuple(POLICY)
_ANGLE_EPS_DEG = 1e-9


@dataclass(frozen=True)
class StepperConfig:
    """Limits of the stepper; see the module docstring for their use."""

    step_deg: float = 5.0
    max_angle_jump_deg: float = 90.0
    min_speed_rpm: float = 10.0
    max_speed_rpm: float = 20000.0
    pressure_timeout_s: float = 0.1
    max_pressure_pa: float = 3.0e7
    pressure_buffer_size: int = 4096

    def __post_init__(self):
        """Refuse limits the stepper cannot work with."""
        steps = FULL_CYCLE_DEG / self.step_deg if self.step_deg > 0 else 0.0
        if not (self.step_deg > 0 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(f'step_deg = {self.step_deg}: must divide 720 deg')
        if not 0 < self.max_angle_jump_deg < FULL_CYCLE_DEG / 2:
            raise ValueError(
                f'max_angle_jump_deg = {self.max_angle_jump_deg}: must be in (0, 360)')
        if not 0 < self.min_speed_rpm < self.max_speed_rpm:
            raise ValueError('speed limits: need 0 < min_speed_rpm < max_speed_rpm')
        if not self.pressure_timeout_s > 0:
            raise ValueError(f'pressure_timeout_s = {self.pressure_timeout_s}: must be > 0')
        if not self.max_pressure_pa > 0:
            raise ValueError(f'max_pressure_pa = {self.max_pressure_pa}: must be > 0')
        if self.pressure_buffer_size < 2:
            raise ValueError('pressure_buffer_size: must be >= 2')

    @property
    def steps_per_cycle(self):
        """Solver steps in one 720 deg cycle."""
        return int(round(FULL_CYCLE_DEG / self.step_deg))


@dataclass(frozen=True)
class StepRequest:
    """
    One solver step: the inputs of `Simulation.step` and the crank step's stamp.

    after_gap: the input had a gap (or a restart) since the step before, so the
    solver must not integrate across it (`Simulation.resume_after_gap`).
    """

    step_index: int
    crank_angle_deg: float
    stamp_ns: int
    speed_rpm: float
    cylinder_pressure_pa: float
    speed_source: str = 'message'
    pressure_source: str = 'measured'
    after_gap: bool = False


def follows_a_gap(request, solver_angle_deg, step_deg):
    """
    Tell whether a solver last stepped at solver_angle_deg must restart before request.

    True when the request says it follows a gap, or when it does not advance the
    solver by exactly one step_deg (a step across lost input); False for a solver
    that has not stepped yet (None). The queue's cycle skipping keeps one step_deg.
    """
    if solver_angle_deg is None:
        return False
    if request.after_gap:
        return True
    advance_deg = (request.crank_angle_deg - solver_angle_deg) % FULL_CYCLE_DEG
    return not math.isclose(advance_deg, step_deg, abs_tol=1e-9)


# One accepted crank sample, its angle unwrapped (counting on past 720 deg).
_Crank = namedtuple('_Crank', ['stamp_ns', 'unwrapped_deg', 'speed_rpm'])


class CrankStepper:
    """Schedules solver steps from crank-angle and pressure samples (not thread-safe)."""

    def __init__(self, config=None):
        """Start with no sample seen."""
        self.config = config or StepperConfig()
        self.crank_received = 0
        self.pressure_received = 0
        self.blocks_received = 0
        self.rejected = Counter()
        self.rejected_total = 0
        self.steps_made = 0
        self.steps_skipped = 0
        self.resyncs = 0
        self._last = None
        self._candidate = None
        self._last_step = None
        self._waiting = deque()
        self._pressure = deque()
        self._last_pressure_stamp_ns = 0
        self._last_good_pressure_pa = None
        self._last_good_speed_rpm = None
        self._gap_pending = False   # the next step to be made follows a gap
        self._timeout_ns = self.config.pressure_timeout_s * 1e9

    # -- crank angle -------------------------------------------------------

    def add_crank(self, stamp_ns, angle_deg, speed_rpm):
        """Take one crank sample; return the steps now ready, in order."""
        self.crank_received += 1
        last = self._last
        # The common case inline (a sample that follows the last one, no step angle passed):
        # 1 deg samples at 6000 rpm are 36,000 calls per second. Anything else, and NaN
        # (every comparison with it is false), takes the checked path below.
        if last is not None and 0.0 <= angle_deg < FULL_CYCLE_DEG and \
                -math.inf < speed_rpm < math.inf:
            cfg = self.config
            dt_ns = stamp_ns - last.stamp_ns
            delta = (angle_deg - last.unwrapped_deg) % FULL_CYCLE_DEG
            speed = self._last_good_speed_rpm or cfg.min_speed_rpm
            if 0 < dt_ns and dt_ns * speed * 6e-9 <= cfg.max_angle_jump_deg \
                    and delta <= cfg.max_angle_jump_deg:
                self._candidate = None
                sample = _Crank(stamp_ns, last.unwrapped_deg + delta, speed_rpm)
                step = cfg.step_deg
                next_step_deg = (math.floor(last.unwrapped_deg / step + _ANGLE_EPS_DEG) + 1) * step
                if sample.unwrapped_deg + _ANGLE_EPS_DEG >= next_step_deg:
                    self._schedule(last, sample)
                self._last = sample
                return self._release(stamp_ns) if self._waiting else []
        return self._add_crank_checked(stamp_ns, angle_deg, speed_rpm)

    def _add_crank_checked(self, stamp_ns, angle_deg, speed_rpm):
        """add_crank with every check, for the first sample and for bad ones."""
        if not (math.isfinite(angle_deg) and math.isfinite(speed_rpm)):
            return self._reject('non_finite')
        if not 0.0 <= angle_deg < FULL_CYCLE_DEG:
            return self._reject('angle_out_of_range')
        if stamp_ns <= 0:
            return self._reject('zero_stamp')
        last = self._last
        if last is None:
            self._start(_Crank(stamp_ns, angle_deg, speed_rpm))
            return self._release(stamp_ns)
        reason, sample = self._follow(last, stamp_ns, angle_deg, speed_rpm)
        if reason is None:
            self._candidate = None
            self._schedule(last, sample)
            self._last = sample
        elif reason == 'stamp_out_of_order':
            # Never a candidate: re-synchronizing on it would step back in time.
            return self._reject(reason)
        elif not self._resync(stamp_ns, angle_deg, speed_rpm):
            self._candidate = (stamp_ns, angle_deg, speed_rpm)
            return self._reject(reason)
        return self._release(stamp_ns)

    def add_block(self, stamps_ns, angles_deg, pressures_pa, speed_rpm):
        """
        Take a block of samples (one stamp, angle and pressure each); return the steps ready.

        Each sample goes through add_pressure, then add_crank, so a block is taken
        exactly as the same samples on the two per-sample topics would be.
        """
        self.blocks_received += 1
        if not len(stamps_ns) == len(angles_deg) == len(pressures_pa):
            return self._reject('block_lengths')
        ready = []
        add_pressure, add_crank = self.add_pressure, self.add_crank
        for stamp_ns, angle_deg, pressure_pa in zip(stamps_ns, angles_deg, pressures_pa):
            ready += add_pressure(stamp_ns, pressure_pa)
            ready += add_crank(stamp_ns, angle_deg, speed_rpm)
        return ready

    def reject(self, reason):
        """Count an input dropped before it reached the stepper (e.g. 'malformed')."""
        self._reject(reason)

    def _reject(self, reason):
        self.rejected[reason] += 1
        self.rejected_total += 1
        return []

    def _follow(self, last, stamp_ns, angle_deg, speed_rpm):
        """Place a sample after `last`: (None, sample) when it follows, else (reason, None)."""
        dt_ns = stamp_ns - last.stamp_ns
        if dt_ns <= 0:
            return 'stamp_out_of_order', None
        cfg = self.config
        speed = self._last_good_speed_rpm or cfg.min_speed_rpm
        # The time the engine needs for max_angle_jump_deg: beyond it the angle is ambiguous.
        if dt_ns * speed * 6e-9 > cfg.max_angle_jump_deg:
            return 'time_gap', None
        delta = (angle_deg - last.unwrapped_deg) % FULL_CYCLE_DEG
        if delta > cfg.max_angle_jump_deg:
            backwards = delta >= FULL_CYCLE_DEG / 2
            return ('angle_backwards' if backwards else 'angle_jump'), None
        return None, _Crank(stamp_ns, last.unwrapped_deg + delta, speed_rpm)

    def _resync(self, stamp_ns, angle_deg, speed_rpm):
        """Restart at the last rejected sample when this one follows it."""
        if self._candidate is None:
            return False
        c_stamp, c_angle, c_speed = self._candidate
        reason, _ = self._follow(_Crank(c_stamp, c_angle, c_speed), stamp_ns, angle_deg,
                                 speed_rpm)
        if reason is not None:
            return False
        self._candidate = None
        self.resyncs += 1
        self._gap_pending = True
        # Steps from before the gap keep waiting for their pressure (the node may take it
        # after later crank samples): the gap is not crank-stream time they waited.
        gap_ns = c_stamp - self._last.stamp_ns
        self._waiting = deque(w[:-1] + (w[-1] + gap_ns,) for w in self._waiting)
        old_deg = self._last.unwrapped_deg
        start_deg = old_deg + ((c_angle - old_deg) % FULL_CYCLE_DEG or FULL_CYCLE_DEG)
        step = self.config.step_deg
        first_k = math.ceil(start_deg / step - _ANGLE_EPS_DEG)
        self.steps_skipped += max(0, first_k - 1 - math.floor(old_deg / step + _ANGLE_EPS_DEG))
        self._start(_Crank(c_stamp, start_deg, c_speed))
        _, sample = self._follow(self._last, stamp_ns, angle_deg, speed_rpm)
        self._schedule(self._last, sample)
        self._last = sample
        return True

    def _start(self, sample):
        """First sample, or a re-synchronization: steps resume from here."""
        self._last = sample
        self._last_step = None
        k = math.ceil(sample.unwrapped_deg / self.config.step_deg - _ANGLE_EPS_DEG)
        if abs(k * self.config.step_deg - sample.unwrapped_deg) <= _ANGLE_EPS_DEG:
            self._emit(k, sample.stamp_ns, sample.speed_rpm, None)

    def _schedule(self, before, after):
        """Queue the steps at multiples of step_deg in (before, after]."""
        step = self.config.step_deg
        span_deg = after.unwrapped_deg - before.unwrapped_deg
        k = math.floor(before.unwrapped_deg / step + _ANGLE_EPS_DEG) + 1
        while k * step <= after.unwrapped_deg + _ANGLE_EPS_DEG:
            frac = min(1.0, (k * step - before.unwrapped_deg) / span_deg)
            stamp = before.stamp_ns + round(frac * (after.stamp_ns - before.stamp_ns))
            if before.speed_rpm > 0 and after.speed_rpm > 0:
                speed = before.speed_rpm + frac * (after.speed_rpm - before.speed_rpm)
            else:
                speed = after.speed_rpm
            rate = span_deg / ((after.stamp_ns - before.stamp_ns) * 1e-9) / 6.0
            self._emit(k, stamp, speed, rate)
            k += 1

    def _emit(self, k, stamp_ns, speed_rpm, bracket_rate_rpm):
        """Queue step k unless no usable speed is known."""
        speed, source = self._speed(k, stamp_ns, speed_rpm, bracket_rate_rpm)
        self._last_step = (k, stamp_ns)
        if speed is None:
            self.steps_skipped += 1
            return
        angle = (k % self.config.steps_per_cycle) * self.config.step_deg
        # The restart flag goes with the first step scheduled after a gap, whenever the
        # steps before it are released; the deadline is when its pressure times out.
        after_gap, self._gap_pending = self._gap_pending, False
        self._waiting.append((k, angle, stamp_ns, speed, source, after_gap,
                              stamp_ns + self._timeout_ns))

    def _speed(self, k, stamp_ns, speed_rpm, bracket_rate_rpm):
        """Pick the message's speed, else the angle rate; the last good one when absurd."""
        if speed_rpm > 0:
            speed, source = speed_rpm, 'message'
        elif self._last_step is not None and self._last_step[0] == k - 1:
            dt_s = (stamp_ns - self._last_step[1]) * 1e-9
            speed = self.config.step_deg / dt_s / 6.0 if dt_s > 0 else math.inf
            source = 'derived'
        else:
            speed, source = bracket_rate_rpm, 'derived'
        cfg = self.config
        if speed is not None:
            if cfg.min_speed_rpm <= speed <= cfg.max_speed_rpm:
                self._last_good_speed_rpm = speed
                return speed, source
            self._reject('speed_absurd')
        if self._last_good_speed_rpm is None:
            return None, source
        return self._last_good_speed_rpm, 'last_good'

    # -- cylinder pressure -------------------------------------------------

    def add_pressure(self, stamp_ns, pressure_pa):
        """Take one pressure sample; return the steps now ready, in order."""
        self.pressure_received += 1
        # NaN fails every comparison; a stamp after the last good one (>= 0) is not zero.
        if not (0.0 <= pressure_pa <= self.config.max_pressure_pa
                and stamp_ns > self._last_pressure_stamp_ns):
            if not math.isfinite(pressure_pa):
                return self._reject('non_finite')
            if pressure_pa < 0.0:
                return self._reject('negative_pressure')
            if pressure_pa > self.config.max_pressure_pa:
                return self._reject('pressure_too_high')
            if stamp_ns <= 0:
                return self._reject('zero_stamp')
            return self._reject('stamp_out_of_order')
        self._last_pressure_stamp_ns = stamp_ns
        self._last_good_pressure_pa = pressure_pa
        buf = self._pressure
        buf.append((stamp_ns, pressure_pa))
        if len(buf) > self.config.pressure_buffer_size:
            buf.popleft()
        if not self._waiting:
            return []
        return self._release(None)

    def _pressure_at(self, stamp_ns, timeout_ns):
        """
        Return (pressure, source) at stamp_ns, or None when no later sample is there yet.

        Interpolated between the bracketing samples ('measured'); across a gap longer
        than the timeout, the sample before the gap ('last_good').
        """
        buf = self._pressure
        if not buf or buf[-1][0] < stamp_ns:
            return None
        while len(buf) >= 2 and buf[1][0] <= stamp_ns:
            buf.popleft()
        t0, p0 = buf[0]
        if t0 >= stamp_ns or len(buf) == 1:
            return p0, 'measured' if t0 - stamp_ns <= timeout_ns else 'last_good'
        t1, p1 = buf[1]
        if t1 - t0 > timeout_ns:
            return p0, 'last_good'
        return p0 + (p1 - p0) * ((stamp_ns - t0) / (t1 - t0)), 'measured'

    def _release(self, crank_stamp_ns):
        """Pop the waiting steps whose pressure is known or has timed out."""
        ready = []
        timeout_ns = self._timeout_ns
        while self._waiting:
            k, angle, stamp, speed, speed_source, after_gap, deadline_ns = self._waiting[0]
            paired = self._pressure_at(stamp, timeout_ns)
            if paired is None:
                if crank_stamp_ns is None or crank_stamp_ns <= deadline_ns:
                    break
                paired = (self._last_good_pressure_pa, 'last_good')
            pressure, source = paired
            if source == 'last_good':
                self._reject('pressure_timeout')
            self._waiting.popleft()
            if pressure is None:
                self.steps_skipped += 1
                continue
            self.steps_made += 1
            ready.append(StepRequest(k, angle, stamp, speed, pressure, speed_source, source,
                                     after_gap))
        return ready

    @property
    def received(self):
        """Count the samples (and blocks) taken, valid or not, by kind."""
        return {'crank': self.crank_received, 'pressure': self.pressure_received,
                'block': self.blocks_received}

    @property
    def waiting_steps(self):
        """Count the steps scheduled but still waiting for their pressure."""
        return len(self._waiting)

    @property
    def last_crank_stamp_ns(self):
        """Stamp of the last accepted crank sample (0 before the first)."""
        return self._last.stamp_ns if self._last else 0


class StepQueue:
    """
    Bounded, thread-safe queue of StepRequests for the solver worker.

    When the solver falls behind and the queue is full, the node skips whole
    cycles: new steps are dropped (counted in `steps_dropped`) until the crank
    comes back to the step after the last queued one with the queue at most half
    full. The solver thus always advances by one step, with its state carried over
    the skipped cycles (the motion is periodic), never by a long step whose cost
    would grow; the lag stays below `maxsize` steps and memory is bounded. The
    solver's cycle count then counts solved cycles, fewer than the engine's.
    """

    def __init__(self, maxsize, steps_per_cycle):
        """Create an empty queue of at most maxsize steps."""
        if maxsize < 1:
            raise ValueError(f'step queue size = {maxsize}: must be >= 1')
        self.maxsize = maxsize
        self.steps_per_cycle = steps_per_cycle
        self.steps_dropped = 0
        self.cycles_skipped = 0
        self._resume_at = None
        self._puts = [0, 0.0, 0.0]    # since input_pace_s: steps put, first and last time
        self._items = deque()
        self._cond = threading.Condition()
        self._closed = False

    def put(self, request):
        """Queue request, or drop it while skipping (see the class docstring)."""
        with self._cond:
            now = time.monotonic()
            if not self._puts[0]:
                self._puts[1] = now
            self._puts[0] += 1
            self._puts[2] = now
            if self._resume_at is not None:
                if (request.step_index % self.steps_per_cycle != self._resume_at
                        or len(self._items) > self.maxsize // 2):
                    self.steps_dropped += 1
                    return
                self._resume_at = None
            if len(self._items) >= self.maxsize:
                self._resume_at = (self._items[-1].step_index + 1) % self.steps_per_cycle
                self.cycles_skipped += 1
                self.steps_dropped += 1
                return
            self._items.append(request)
            self._cond.notify()

    def input_pace_s(self):
        """
        Return the mean time between the steps put since the last call [s] (nan: < 2 steps).

        Queued and dropped steps alike: the pace the input sets, which the solver must keep.
        """
        with self._cond:
            n, first, last = self._puts
            self._puts = [0, 0.0, 0.0]
        return (last - first) / (n - 1) if n >= 2 else math.nan

    def get_batch(self, max_n, timeout_s=None):
        """Pop the oldest items, at most max_n ([] after close() or on timeout)."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout_s)
            return [self._items.popleft() for _ in range(min(max_n, len(self._items)))]

    def close(self):
        """Wake the consumer; get_batch() returns [] once the queue is empty."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def __len__(self):
        """Count the steps queued now."""
        with self._cond:
            return len(self._items)
