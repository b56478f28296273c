"""Crank-step scheduling: step angles, stamps, pressure pairing, speed and bad input."""

import math
import time

import pytest

from skirt_ros.stepping import CrankStepper, StepperConfig, StepQueue, StepRequest

T0_NS = 1_000_000_000
RPM = 1000.0
DT_PER_DEG_NS = 1e9 / (6.0 * RPM)  # 166666.67 ns per degree at 1000 rpm


def stamp(deg_travelled):
    """Stamp of a sample deg_travelled degrees after the start."""
    return T0_NS + round(deg_travelled * DT_PER_DEG_NS)


def run(stepper, start_deg, n, res_deg=1.0, speed=RPM, pressure=lambda t: 1e5 + t * 1e-6):
    """Feed pressure then crank samples; return all steps made."""
    steps = []
    for i in range(n):
        t = stamp(i * res_deg)
        steps += stepper.add_pressure(t, pressure(t))
        steps += stepper.add_crank(t, (start_deg + i * res_deg) % 720.0, speed)
    return steps


def test_one_cycle_from_zero_gives_144_steps_at_multiples_of_5_deg():
    steps = run(CrankStepper(), 0.0, 721)
    assert len(steps) == 145
    assert [s.crank_angle_deg for s in steps[:144]] == [5.0 * k for k in range(144)]
    assert steps[144].crank_angle_deg == 0.0
    assert [s.step_index for s in steps] == list(range(145))
    # a step on a sample takes that sample's stamp exactly
    assert all(s.stamp_ns == stamp(5 * s.step_index) for s in steps)


def test_mid_cycle_start_wraps_at_720_and_keeps_counting():
    steps = run(CrankStepper(), 263.0, 2 * 720)
    assert steps[0].crank_angle_deg == 265.0
    angles = [s.crank_angle_deg for s in steps]
    i_wrap = angles.index(0.0)
    assert angles[i_wrap - 1] == 715.0
    assert steps[i_wrap].step_index == 144
    assert len(steps) == 288


def test_stamp_is_interpolated_between_bracketing_samples():
    # 3 deg resolution: 5 deg lies 2/3 of the way from 3 to 6 deg
    steps = run(CrankStepper(), 0.0, 10, res_deg=3.0)
    by_angle = {s.crank_angle_deg: s for s in steps}
    assert by_angle[5.0].stamp_ns == stamp(5.0)
    assert by_angle[10.0].stamp_ns == stamp(10.0)
    assert by_angle[25.0].stamp_ns == stamp(25.0)


def test_several_steps_between_two_messages():
    # 17 deg resolution: each sample passes 3 or 4 step angles
    steps = run(CrankStepper(), 0.0, 30, res_deg=17.0)
    assert [s.step_index for s in steps] == list(range(len(steps)))
    assert len(steps) == math.floor(29 * 17 / 5) + 1
    for s in steps:
        assert abs(s.stamp_ns - stamp(5 * s.step_index)) <= 1


def test_pressure_is_interpolated_to_the_step_stamp_whichever_arrives_first():
    def p_of(t):
        return 2e5 + 0.3 * (t - T0_NS)  # up to 5 MPa at 100 deg

    # crank first, pressure later, and at other stamps (every 0.7 deg)
    st = CrankStepper()
    steps = []
    for i in range(100):
        steps += st.add_crank(stamp(i), float(i), RPM)
    assert steps == [] and st.waiting_steps == 20  # no pressure yet: steps wait
    for j in range(200):
        t = stamp(0.7 * j)
        steps += st.add_pressure(t, p_of(t))
    assert len(steps) == 20  # steps 0..95 deg
    for s in steps:
        assert s.cylinder_pressure_pa == pytest.approx(p_of(s.stamp_ns), rel=1e-12)
        assert s.pressure_source == 'measured'


def test_first_sample_waits_for_its_pressure():
    st = CrankStepper()
    assert st.add_crank(stamp(0), 0.0, RPM) == []
    assert st.waiting_steps == 1
    (s,) = st.add_pressure(stamp(0), 1.5e5)
    assert (s.crank_angle_deg, s.cylinder_pressure_pa) == (0.0, 1.5e5)


def test_speed_is_derived_from_the_angle_rate_when_unknown():
    steps = run(CrankStepper(), 0.0, 200, speed=0.0)
    assert steps[0].step_index == 1  # no rate at the first sample: step 0 skipped
    for s in steps:
        assert s.speed_source == 'derived'
        assert s.speed_rpm == pytest.approx(RPM, rel=1e-6)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -1.0, 720.0, 1000.0])
def test_bad_angle_is_dropped_and_counted(bad):
    st = CrankStepper()
    run(st, 0.0, 50)
    assert st.add_crank(stamp(50), bad, RPM) == []
    reason = 'non_finite' if not math.isfinite(bad) else 'angle_out_of_range'
    assert st.rejected == {reason: 1}
    st.add_pressure(stamp(60), 1e5)
    more = [s for i in range(51, 60) for s in st.add_crank(stamp(i), float(i), RPM)]
    # the step at 50 deg is made from the good neighbours 49 and 51 deg
    assert [s.crank_angle_deg for s in more] == [50.0, 55.0]
    assert abs(more[0].stamp_ns - stamp(50)) <= 1


@pytest.mark.parametrize('bad, reason', [
    (math.nan, 'non_finite'), (-math.inf, 'non_finite'), (-5.0, 'negative_pressure')])
def test_bad_pressure_is_dropped_and_interpolation_uses_good_neighbours(bad, reason):
    st = CrankStepper()
    st.add_pressure(stamp(0), 1e5)
    assert st.add_pressure(stamp(2), bad) == []
    st.add_pressure(stamp(10), 2e5)
    steps = [s for i in range(11) for s in st.add_crank(stamp(i), float(i), RPM)]
    assert [s.cylinder_pressure_pa for s in steps] == pytest.approx([1e5, 1.5e5, 2e5], rel=1e-6)
    assert st.rejected == {reason: 1}


def test_zero_and_out_of_order_stamps_are_dropped():
    st = CrankStepper()
    run(st, 0.0, 20)
    assert st.add_crank(0, 20.0, RPM) == []
    assert st.add_crank(stamp(10), 20.0, RPM) == []
    assert st.add_pressure(0, 1e5) == []
    assert st.add_pressure(stamp(3), 1e5) == []
    assert st.rejected == {'zero_stamp': 2, 'stamp_out_of_order': 2}
    assert st.add_pressure(stamp(20), 1e5) == []
    assert [s.crank_angle_deg for s in st.add_crank(stamp(20), 20.0, RPM)] == [20.0]


def test_single_backwards_or_jumping_sample_is_dropped_without_steps():
    st = CrankStepper()
    steps = run(st, 0.0, 30)
    n = len(steps)
    assert st.add_crank(stamp(30), 3.0, RPM) == []      # backwards
    assert st.add_crank(stamp(30.5), 200.0, RPM) == []  # jump of 171 deg
    st.add_pressure(stamp(31), 1e5)
    assert [s.crank_angle_deg for s in st.add_crank(stamp(31), 31.0, RPM)] == [30.0]
    assert st.rejected == {'angle_backwards': 1, 'angle_jump': 1}
    assert st.resyncs == 0 and st.steps_made == n + 1


def test_restarted_producer_resynchronizes_and_counts_skipped_steps():
    st = CrankStepper()
    run(st, 0.0, 401)  # last good sample at 400 deg, last step at 400
    made = st.steps_made
    steps = []
    for i in range(20):  # producer restarts at 100 deg
        t = stamp(401 + i)
        st.add_pressure(t, 1e5)
        steps += st.add_crank(t, 100.0 + i, RPM)
    assert st.rejected == {'angle_backwards': 1}
    assert st.resyncs == 1
    # no step across the gap: 405..715 and 0..95 deg of the next cycle are skipped
    assert st.steps_skipped == (720 - 405) // 5 + 100 // 5
    assert [s.crank_angle_deg for s in steps] == [100.0, 105.0, 110.0, 115.0]
    assert steps[0].step_index == 144 + 20
    assert st.steps_made == made + 4


def test_absurd_speed_uses_the_last_good_speed():
    st = CrankStepper()
    run(st, 0.0, 10)
    steps = []
    for i in range(10, 20):
        st.add_pressure(stamp(i), 1e5)
        steps += st.add_crank(stamp(i), float(i), 1e6)
    assert [s.speed_source for s in steps] == ['last_good', 'last_good']
    assert [s.speed_rpm for s in steps] == [RPM, RPM]
    assert st.rejected['speed_absurd'] == 2


def test_absurd_speed_with_no_good_speed_yet_skips_the_step():
    # derived over 1 deg in 1 ns: absurd
    st2 = CrankStepper()
    st2.add_pressure(1, 1e5)
    st2.add_pressure(10, 1e5)
    st2.add_crank(1, 4.0, 0.0)
    assert st2.add_crank(2, 5.0, 0.0) == []
    assert st2.rejected == {'speed_absurd': 1} and st2.steps_skipped == 1


def test_missing_pressure_times_out_and_uses_the_last_good_value():
    cfg = StepperConfig(pressure_timeout_s=0.01)  # 60 deg at 1000 rpm
    st = CrankStepper(cfg)
    steps = run(st, 0.0, 11)  # pressure up to 10 deg
    last_p = steps[-1].cylinder_pressure_pa
    for i in range(11, 102):  # crank only
        steps += st.add_crank(stamp(i), float(i), RPM)
    late = steps[3:]
    # steps at 15..40 deg are more than 10 ms behind the crank at 100 deg
    assert [s.crank_angle_deg for s in late] == [15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
    assert all(s.pressure_source == 'last_good' and s.cylinder_pressure_pa == last_p
               for s in late)
    assert st.rejected == {'pressure_timeout': 6}
    assert st.waiting_steps == 12  # 45..100 deg: not timed out yet


def test_pressure_gap_longer_than_the_timeout_is_not_interpolated():
    cfg = StepperConfig(pressure_timeout_s=0.01)  # 60 deg at 1000 rpm
    st = CrankStepper(cfg)
    steps = run(st, 0.0, 11, pressure=lambda t: 1e5)  # pressure up to 10 deg
    for i in range(11, 50):  # crank only, not yet timed out
        steps += st.add_crank(stamp(i), float(i), RPM)
    assert len(steps) == 3
    steps += st.add_pressure(stamp(50), 9e5)  # the gap 10..50 deg is 6.7 ms: interpolated
    assert [s.cylinder_pressure_pa for s in steps[3:]] == pytest.approx(
        [1e5 + 8e5 * (a - 10) / 40 for a in (15, 20, 25, 30, 35, 40, 45)], rel=1e-6)
    for i in range(50, 201):
        steps += st.add_crank(stamp(i), float(i), RPM)
    n = len(steps)
    steps += st.add_pressure(stamp(201), 2e6)  # gap 50..201 deg = 25 ms > 10 ms
    late = steps[n:]
    assert [s.crank_angle_deg for s in late][-1] == 200.0
    assert all(s.cylinder_pressure_pa == 9e5 and s.pressure_source == 'last_good'
               for s in late)
    assert st.rejected['pressure_timeout'] == (200 - 55) // 5 + 1


def test_pressure_buffer_and_waiting_steps_stay_bounded():
    cfg = StepperConfig(pressure_buffer_size=64)
    st = CrankStepper(cfg)
    for i in range(10_000):
        st.add_pressure(stamp(i), 1e5)
    assert len(st._pressure) == 64
    for i in range(10_000):
        st.add_crank(stamp(20_000 + i), float(i % 720), RPM)
    assert st.waiting_steps <= cfg.pressure_timeout_s * 6 * RPM / 5 + 1


@pytest.mark.parametrize('kwargs', [
    {'step_deg': 7.0}, {'step_deg': 0.0}, {'max_angle_jump_deg': 400.0},
    {'min_speed_rpm': 0.0}, {'pressure_timeout_s': 0.0}, {'max_pressure_pa': 0.0}])
def test_bad_limits_are_refused_with_the_name(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs)).split('_')[0]):
        StepperConfig(**kwargs)


def test_step_queue_skips_whole_cycles_when_full():
    q = StepQueue(4, steps_per_cycle=10)
    requests = [StepRequest(k, 5.0 * (k % 10), k, RPM, 1e5) for k in range(40)]
    for r in requests[:6]:  # 0..3 queued; 4 overflows: resume at index 4 of a later cycle
        q.put(r)
    assert [r.step_index for r in q._items] == [0, 1, 2, 3]
    assert [r.step_index for r in q.get_batch(1, 0)] == [0]
    for r in requests[6:15]:  # 14 % 10 == 4 but the queue is still more than half full
        q.put(r)
    assert [r.step_index for r in q.get_batch(1, 0)] == [1]
    for r in requests[15:26]:  # 24 % 10 == 4 with 2 queued: resumes
        q.put(r)
    taken = [r.step_index for r in q.get_batch(10, 0)]   # all that are queued
    assert taken == [2, 3, 24, 25]  # step 3 -> 24: one 5-deg step, two cycles later
    assert q.steps_dropped == 24 - 4 and q.cycles_skipped == 1
    q.close()
    assert q.get_batch(10, None) == []


def test_step_queue_measures_the_pace_of_every_step_put_queued_or_dropped():
    q = StepQueue(2, steps_per_cycle=10)
    assert math.isnan(q.input_pace_s())
    t0 = time.monotonic()
    for k in range(5):      # 2 queued, 3 dropped: the input's pace counts them all
        q.put(StepRequest(k, 5.0 * k, k, RPM, 1e5))
        time.sleep(0.01)
    span = time.monotonic() - t0
    pace = q.input_pace_s()
    assert q.steps_dropped == 3
    # 4 intervals of at least the 10 ms slept, within the time the loop took.
    assert 0.01 <= pace <= span / 4
    assert math.isnan(q.input_pace_s())       # each call measures from the last one


# -- gaps, restarts and implausible input (issue 16) ----------------------------------------

def feed(stepper, stamps_ns, angles_deg, pressure=lambda t: 1e5, speed=RPM):
    """Feed one pressure and one crank sample per (stamp, angle); return the steps made."""
    steps = []
    for t, a in zip(stamps_ns, angles_deg):
        steps += stepper.add_pressure(t, pressure(t))
        steps += stepper.add_crank(t, a % 720.0, speed)
    return steps


def test_a_300_deg_gap_resumes_after_it_without_steps_across():
    st = CrankStepper()
    before = run(st, 0.0, 401)                        # 0..400 deg
    # 50 ms without samples at 1000 rpm: the crank turned 300 deg meanwhile
    after = feed(st, [stamp(d) for d in range(701, 760)], range(701, 760))
    assert st.rejected == {'time_gap': 1}             # 15 ms (90 deg) is the longest wait
    assert st.resyncs == 1
    assert before[-1].crank_angle_deg == 400.0
    assert [s.crank_angle_deg for s in after] == [5.0 * k for k in range(141, 144)] + \
        [5.0 * k for k in range(0, 8)]                # from 705 deg on, nothing before
    assert [s.after_gap for s in after] == [True] + [False] * 10
    assert st.steps_skipped == (705 - 405) // 5
    assert all(b.stamp_ns > a.stamp_ns for a, b in zip(before + after, (before + after)[1:]))


def test_a_late_pressure_across_a_crank_gap_pairs_with_its_step_and_the_gap_flag_waits():
    # The node takes the two topics in separate callbacks, so a pressure sample can be
    # taken after crank samples stamped later. Here the pressure for 400 deg comes after
    # the crank's 300 deg gap: the step at 400 deg must still pair with it (the gap is not
    # crank-stream time that the step waited), and the restart flag belongs to the first
    # step after the gap, not to the step before it that was released last.
    st = CrankStepper(StepperConfig(pressure_timeout_s=0.02))
    pressure = lambda t: 1e5 + t * 1e-6                # noqa: E731
    before = run(st, 0.0, 400)                        # 0..399 deg
    before += st.add_crank(stamp(400), 400.0, RPM)    # its pressure is late
    after = []
    for d in range(701, 704):                         # the gap, then a resync at 702
        after += st.add_crank(stamp(d), float(d % 720), RPM)
    assert st.resyncs == 1 and after == []            # 400 deg still waits for its pressure
    after += st.add_pressure(stamp(400), pressure(stamp(400)))
    after += feed(st, [stamp(d) for d in range(704, 720)], range(704, 720))
    assert [s.crank_angle_deg for s in after] == [400.0, 705.0 % 720, 710.0, 715.0]
    assert [s.after_gap for s in after] == [False, True, False, False]
    assert [s.pressure_source for s in after] == ['measured'] * 4
    assert after[0].cylinder_pressure_pa == pressure(stamp(400))
    assert st.rejected == {'time_gap': 1}
    # a pressure that never comes still times out, after pressure_timeout_s of crank time
    # past the gap (120 deg at 1000 rpm), with the last good pressure
    st.add_crank(stamp(720), 0.0, RPM)
    late = []
    for d in range(721, 845):
        late += st.add_crank(stamp(d), float(d % 720), RPM)
    assert [s.crank_angle_deg for s in late] == [0.0] and late[0].pressure_source == 'last_good'
    assert late[0].stamp_ns == stamp(720) and st.rejected['pressure_timeout'] == 1


def test_a_restart_5_s_later_is_a_time_gap_not_49_deg_of_invented_steps():
    st = CrankStepper()
    run(st, 0.0, 201)                                 # last good sample: 200 deg
    t_restart = stamp(200) + 5 * 10**9
    # the new engine starts 49 deg further on, 5 s later
    after = feed(st, [t_restart + stamp(i) - T0_NS for i in range(40)],
                 [249.0 + i for i in range(40)])
    assert st.rejected == {'time_gap': 1} and st.resyncs == 1
    # no step between 200 and 249 deg: none is invented with the stale pressure
    assert after[0].crank_angle_deg == 250.0 and after[0].after_gap
    assert all(s.stamp_ns > t_restart for s in after)
    assert not any(s.after_gap for s in after[1:])
    assert st.steps_skipped == (245 - 205) // 5 + 1


def test_a_single_late_sample_is_dropped_and_the_stream_goes_on():
    # One sample 20 ms late (a stamp glitch) is a time gap; the next one follows the
    # last good sample again, so nothing re-synchronizes.
    st = CrankStepper()
    run(st, 0.0, 101)
    assert st.add_crank(stamp(100) + 20_000_000, 101.0, RPM) == []
    steps = feed(st, [stamp(d) for d in range(101, 111)], range(101, 111))
    assert st.rejected == {'time_gap': 1} and st.resyncs == 0
    assert [s.crank_angle_deg for s in steps] == [105.0, 110.0]
    assert not any(s.after_gap for s in steps)


def test_the_time_gap_scales_with_the_speed():
    # At 6000 rpm, 90 deg take 2.5 ms: a 3 ms gap is one; at 1000 rpm it is 18 deg.
    ns_per_deg_6000 = 1e9 / 36000.0
    fast = CrankStepper()
    feed(fast, [T0_NS + round(d * ns_per_deg_6000) for d in range(50)], range(50),
         speed=6000.0)
    fast.add_crank(T0_NS + round(49 * ns_per_deg_6000) + 3_000_000, 50.0, 6000.0)
    assert fast.rejected == {'time_gap': 1}
    slow = CrankStepper()
    run(slow, 0.0, 50)
    assert slow.add_crank(stamp(49) + 3_000_000, 50.0, RPM) == []  # a step at 50 waits
    assert slow.rejected == {}


def test_stamps_1_s_backwards_for_10_samples_never_step_into_the_past():
    st = CrankStepper()
    steps = run(st, 0.0, 201)
    last_stamp = steps[-1].stamp_ns
    # 10 samples that follow each other, stamped 1 s in the past
    back = feed(st, [stamp(d) - 10**9 for d in range(201, 211)], range(201, 211))
    assert back == [] and st.resyncs == 0
    assert st.rejected == {'stamp_out_of_order': 20}  # crank and pressure, 10 each
    later = feed(st, [stamp(d) for d in range(211, 231)], range(211, 231))
    assert [s.crank_angle_deg for s in later] == [205.0 + 5 * k for k in range(6)]
    assert all(s.stamp_ns > last_stamp for s in later)
    assert not any(s.after_gap for s in later)


@pytest.mark.parametrize('bad', [1e8, 1e9])
def test_pressure_above_the_plausible_maximum_is_dropped_and_counted(bad):
    st = CrankStepper()
    assert st.add_pressure(stamp(0), 1e5) == []
    assert st.add_pressure(stamp(2), 2e7) == []       # a diesel's peak: kept
    assert st.add_pressure(stamp(4), bad) == []
    st.add_pressure(stamp(10), 1e5)
    steps = [s for i in range(11) for s in st.add_crank(stamp(i), float(i), RPM)]
    # 5 deg lies between the samples at 2 and 10 deg; the one at 4 deg is gone
    assert [s.cylinder_pressure_pa for s in steps] == pytest.approx(
        [1e5, 2e7 + (1e5 - 2e7) * 3 / 8, 1e5], rel=1e-6)
    assert st.rejected == {'pressure_too_high': 1}
    limit = CrankStepper(StepperConfig(max_pressure_pa=2e8))
    assert limit.add_pressure(stamp(0), 1e8) == [] and limit.rejected == {}


def test_steps_with_the_last_good_pressure_say_so():
    cfg = StepperConfig(pressure_timeout_s=0.01)
    st = CrankStepper(cfg)
    run(st, 0.0, 11)
    steps = [s for i in range(11, 200) for s in st.add_crank(stamp(i), float(i), RPM)]
    stale = [s for s in steps if s.pressure_source == 'last_good']
    assert stale and len(stale) == st.rejected['pressure_timeout']


def test_a_block_is_taken_exactly_like_the_same_samples_one_by_one():
    def p_of(t):
        return 1e5 + 0.1 * (t - T0_NS)  # up to 1.4e7 Pa

    stamps = [stamp(d) for d in range(800)]
    degrees = list(range(800))
    degrees[300] = 250.0                              # a sample backwards
    stamps[400] = stamps[399]                         # one stamped like the one before
    one_by_one = CrankStepper()
    expected = feed(one_by_one, stamps, degrees, pressure=p_of)
    blocks = CrankStepper()
    got = []
    for i in range(0, len(degrees), 72):
        got += blocks.add_block(stamps[i:i + 72], [d % 720.0 for d in degrees[i:i + 72]],
                                [p_of(t) for t in stamps[i:i + 72]], RPM)
    assert got == expected and len(got) == 160
    assert blocks.rejected == one_by_one.rejected == {'angle_backwards': 1,
                                                      'stamp_out_of_order': 2}
    assert blocks.received == {'crank': 800, 'pressure': 800, 'block': 12}
    assert blocks.add_block([1, 2], [1.0], [1e5, 1e5], RPM) == []
    assert blocks.rejected['block_lengths'] == 1


def test_a_ramp_to_6000_rpm_with_lost_samples_never_asks_for_a_long_step():
    # 1000 -> 6000 rpm in 3.4 s, 1 deg samples, 30 % lost at random and a burst of 400
    # lost: every step follows the one before by 5 deg, or says it follows a gap.
    import random
    rng = random.Random(16)
    st = CrankStepper()
    t_s, deg, steps = 1.0, 0.0, []
    while t_s < 1.0 + 3.4 + 0.5:
        rpm = 1000.0 + 5000.0 * min(1.0, (t_s - 1.0) / 3.4)
        t_s += 1.0 / (6.0 * rpm)
        deg += 1.0
        lost = rng.random() < 0.3 or 20_000 <= deg < 20_400
        if not lost:
            t = round(t_s * 1e9)
            steps += st.add_pressure(t, 1e5)
            steps += st.add_crank(t, deg % 720.0, rpm)
    assert st.resyncs == 1 and sum(s.after_gap for s in steps) == 1
    advances = [(b.crank_angle_deg - a.crank_angle_deg) % 720.0
                for a, b in zip(steps, steps[1:]) if not b.after_gap]
    assert set(advances) == {5.0}
    assert len(steps) == st.steps_made > 0.95 * deg / 5
