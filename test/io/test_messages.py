"""skirt_ros.io.messages: names match the messages, and every conversion inverts exactly."""

import dataclasses
import math

import numpy as np
import pytest
from skirt_msgs.msg import CycleSummary as CycleSummaryMsg
from skirt_msgs.msg import FilmField
from skirt_msgs.msg import SkirtState

from skirt_ros.core.results import CYCLE_SCALAR_NAMES
from skirt_ros.core.results import CycleSummary
from skirt_ros.core.results import FIELD_ARRAY_NAMES
from skirt_ros.core.results import STATE_SCALAR_NAMES
from skirt_ros.core.results import STATE_TEXT_NAMES
from skirt_ros.core.results import StepResult
from skirt_ros.io import messages

N_AXIAL, N_CIRC = 30, 40
FILM_HEADER_NAMES = {'cycle', 'crank_angle_deg', 'n_axial', 'n_circumferential'}


def msg_names(msg_type):
    return set(msg_type.get_fields_and_field_types()) - {'header'}


def distinct_step():
    """Return a StepResult whose every scalar differs and whose fields are random."""
    rng = np.random.default_rng(7)
    values = {}
    n_bools = 0
    for i, f in enumerate(dataclasses.fields(StepResult)):
        if f.name in STATE_SCALAR_NAMES:
            # the two bools (converged, pressure_stale) get different values: False, True
            values[f.name] = {int: 1000 + i, bool: bool(n_bools % 2)}.get(f.type, 0.5 + 1.25 * i)
            n_bools += f.type is bool
    values['failure_reason'] = 'film 0.01 um below 0.07 um'
    values['axial_position_m'] = np.linspace(0.0, 0.0338, N_AXIAL)
    values['theta_rad'] = rng.uniform(-1.0, 4.0, N_CIRC)
    for name in FIELD_ARRAY_NAMES:
        values[name] = rng.normal(size=(N_AXIAL, N_CIRC)) * 10.0 ** rng.integers(-6, 7)
    return StepResult(**values)


def test_message_fields_equal_dataclass_fields():
    step_names = {f.name for f in dataclasses.fields(StepResult)}
    assert msg_names(SkirtState) == set(STATE_SCALAR_NAMES) | set(STATE_TEXT_NAMES)
    assert not set(STATE_SCALAR_NAMES) & set(STATE_TEXT_NAMES)
    assert msg_names(FilmField) == \
        set(FIELD_ARRAY_NAMES) | set(messages.COORDINATE_NAMES) | FILM_HEADER_NAMES
    assert step_names == set(STATE_SCALAR_NAMES) | set(STATE_TEXT_NAMES) | \
        set(FIELD_ARRAY_NAMES) | set(messages.COORDINATE_NAMES)
    assert msg_names(CycleSummaryMsg) == set(CYCLE_SCALAR_NAMES)
    assert {f.name for f in dataclasses.fields(CycleSummary)} == set(CYCLE_SCALAR_NAMES)


def test_time_ns_round_trip_splits_seconds_and_nanoseconds():
    stamp = messages.time_from_ns(1_700_000_000_123_456_789)
    assert (stamp.sec, stamp.nanosec) == (1_700_000_000, 123_456_789)
    assert messages.time_to_ns(stamp) == 1_700_000_000_123_456_789
    assert messages.time_to_ns(messages.time_from_ns(0)) == 0
    with pytest.raises(ValueError, match='negative'):
        messages.time_from_ns(-1)


def test_state_round_trip_keeps_every_scalar_and_the_stamp():
    step = distinct_step()
    msg = messages.step_to_state_msg(step, messages.time_from_ns(42_000_000_007), 'skirt')
    assert messages.time_to_ns(msg.header.stamp) == 42_000_000_007
    assert msg.header.frame_id == 'skirt'
    back = messages.state_msg_to_dict(msg)
    assert back == {name: getattr(step, name) for name in STATE_SCALAR_NAMES + STATE_TEXT_NAMES}
    assert len(set(back.values())) == len(back)  # distinct values: no field copied to another
    assert type(back['cycle']) is int and type(back['converged']) is bool
    assert back['failure_reason'] == 'film 0.01 um below 0.07 um'


def test_state_accepts_numpy_scalars():
    step = StepResult(cycle=np.int64(4), solver_iterations=np.int32(9),
                      moft_m=np.float32(2.5e-6), converged=np.bool_(False))
    back = messages.state_msg_to_dict(messages.step_to_state_msg(step, messages.time_from_ns(1)))
    assert (back['cycle'], back['solver_iterations'], back['converged']) == (4, 9, False)
    assert back['moft_m'] == pytest.approx(2.5e-6, rel=1e-7)


def test_film_round_trip_is_row_major_float32():
    step = distinct_step()
    msg = messages.step_to_film_msg(step, messages.time_from_ns(5))
    assert (msg.n_axial, msg.n_circumferential) == (N_AXIAL, N_CIRC)
    assert (msg.cycle, msg.crank_angle_deg) == (step.cycle, step.crank_angle_deg)
    # Row-major: element (i, j) sits at i * n_circumferential + j.
    assert msg.film_thickness_m[2 * N_CIRC + 5] == np.float32(step.film_thickness_m[2, 5])
    back = messages.film_msg_to_arrays(msg)
    np.testing.assert_array_equal(back['axial_position_m'], step.axial_position_m)
    np.testing.assert_array_equal(back['theta_rad'], step.theta_rad)
    for name in FIELD_ARRAY_NAMES:
        assert back[name].dtype == np.float32 and back[name].shape == (N_AXIAL, N_CIRC)
        np.testing.assert_array_equal(back[name], getattr(step, name).astype(np.float32))
        np.testing.assert_allclose(back[name], getattr(step, name), rtol=6e-8, atol=0)


def test_film_from_plain_lists_as_an_mcap_reader_gives_them():
    msg = messages.step_to_film_msg(distinct_step(), messages.time_from_ns(5))
    plain = FilmField(n_axial=msg.n_axial, n_circumferential=msg.n_circumferential)
    for name in FIELD_ARRAY_NAMES + messages.COORDINATE_NAMES:
        setattr(plain, name, list(getattr(msg, name)))
    back, ref = messages.film_msg_to_arrays(plain), messages.film_msg_to_arrays(msg)
    for name in ref:
        np.testing.assert_array_equal(back[name], ref[name])


def test_step_result_rebuilt_from_both_messages():
    step = distinct_step()
    stamp = messages.time_from_ns(9)
    rebuilt = StepResult(**messages.state_msg_to_dict(messages.step_to_state_msg(step, stamp)),
                         **messages.film_msg_to_arrays(messages.step_to_film_msg(step, stamp)))
    for name in STATE_SCALAR_NAMES + STATE_TEXT_NAMES:
        assert getattr(rebuilt, name) == getattr(step, name)
    np.testing.assert_allclose(rebuilt.hydrodynamic_pressure_pa, step.hydrodynamic_pressure_pa,
                               rtol=6e-8)


def test_film_with_a_wrongly_shaped_field_names_it():
    step = distinct_step()
    step.fill_fraction = step.fill_fraction.T
    with pytest.raises(ValueError, match=r'fill_fraction has shape \(40, 30\), expected'):
        messages.step_to_film_msg(step, messages.time_from_ns(0))
    msg = messages.step_to_film_msg(distinct_step(), messages.time_from_ns(0))
    msg.contact_pressure_pa = msg.contact_pressure_pa[:-1]
    with pytest.raises(ValueError, match='contact_pressure_pa has 1199 values, expected'):
        messages.film_msg_to_arrays(msg)


def test_cycle_round_trip_keeps_nan_residual_and_flags():
    summary = CycleSummary(cycle=11, speed_rpm=1000.0, fmep_pa=21_500.0, friction_work_j=3.9,
                           mean_power_loss_w=32.5, min_moft_m=1.1e-6,
                           min_moft_crank_angle_deg=365.0, max_hydrodynamic_pressure_pa=4.2e6,
                           max_contact_pressure_pa=1.5e7, periodic_residual=float('nan'),
                           periodic=True)
    msg = messages.cycle_to_msg(summary, messages.time_from_ns(3))
    back = messages.cycle_msg_to_summary(msg)
    assert math.isnan(back.periodic_residual)
    back.periodic_residual = summary.periodic_residual = 0.0
    assert back == summary
