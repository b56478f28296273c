"""
What one solver step and one engine cycle produce.

These dataclasses are the only thing sinks (ROS publishers, MCAP, Rerun) take
from the core. Field names equal those of skirt_msgs/SkirtState,
skirt_msgs/FilmField and skirt_msgs/CycleSummary.
"""

from dataclasses import dataclass, field, fields
import math

import numpy as np


@dataclass
class StepResult:
    """The skirt's lubrication state after one step: SkirtState scalars and FilmField arrays."""

    cycle: int = 0
    crank_angle_deg: float = 0.0
    speed_rpm: float = 0.0
    cylinder_pressure_pa: float = 0.0
    piston_speed_m_s: float = 0.0
    friction_force_n: float = 0.0
    hydrodynamic_friction_force_n: float = 0.0
    contact_friction_force_n: float = 0.0
    power_loss_w: float = 0.0
    moft_m: float = 0.0
    max_hydrodynamic_pressure_pa: float = 0.0
    max_contact_pressure_pa: float = 0.0
    contact_load_n: float = 0.0
    side_force_n: float = 0.0
    eccentricity_top_m: float = 0.0
    eccentricity_bottom_m: float = 0.0
    tilt_rad: float = 0.0
    oil_temperature_c: float = 0.0
    viscosity_pa_s: float = 0.0
    stribeck_number: float = 0.0
    friction_coefficient: float = 0.0
    cavitated_area_fraction: float = 0.0
    solver_iterations: int = 0
    solver_time_s: float = 0.0
    converged: bool = True
    # Why the step failed ('' when converged): the stepper went back to its last good state.
    failure_reason: str = ''
    # The step used the last good cylinder pressure: none arrived within the timeout.
    pressure_stale: bool = False
    # FilmField: grid coordinates and (n_axial, n_circumferential) fields.
    axial_position_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    film_thickness_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    hydrodynamic_pressure_pa: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    fill_fraction: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contact_pressure_pa: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    elastic_deformation_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


FIELD_ARRAY_NAMES = (
    'film_thickness_m',
    'hydrodynamic_pressure_pa',
    'fill_fraction',
    'contact_pressure_pa',
    'elastic_deformation_m',
)
# SkirtState's text fields: not numbers, so kept out of the numeric STATE_SCALAR_NAMES
# (Rerun's scalar columns, the study's series).
STATE_TEXT_NAMES = ('failure_reason',)
STATE_SCALAR_NAMES = tuple(
    f.name for f in fields(StepResult)
    if f.name not in FIELD_ARRAY_NAMES + STATE_TEXT_NAMES + ('axial_position_m', 'theta_rad')
)


@dataclass
class CycleSummary:
    """Figures of one completed 720 deg engine cycle; losses are positive."""

    cycle: int = 0
    speed_rpm: float = 0.0
    fmep_pa: float = 0.0
    friction_work_j: float = 0.0
    mean_power_loss_w: float = 0.0
    min_moft_m: float = 0.0
    min_moft_crank_angle_deg: float = 0.0
    max_hydrodynamic_pressure_pa: float = 0.0
    max_contact_pressure_pa: float = 0.0
    periodic_residual: float = float('nan')
    periodic: bool = False
    # Steps summarised; complete = every step of a whole cycle (720 / solver.step_deg).
    n_steps: int = 0
    complete: bool = False


CYCLE_SCALAR_NAMES = tuple(f.name for f in fields(CycleSummary))


# -- a StepResult in one buffer, for the pipe from the solver process -----------------------

_ARRAY_NAMES = FIELD_ARRAY_NAMES + ('axial_position_m', 'theta_rad')
_VALUE_NAMES = tuple(f.name for f in fields(StepResult) if f.name not in _ARRAY_NAMES)
_ALWAYS_SENT = ('elastic_deformation_m',)
# What a StepResult without its film carries instead: StepResult's own empty defaults.
_NOT_SENT = {f.name: f.default_factory() for f in fields(StepResult) if f.name in _ARRAY_NAMES}


def pack_step_result(result, with_film=True):
    """
    Return result as (values, array shapes, one float64 buffer of its arrays): pickles fast.

    At 1000 rpm the pipe carries 1200 steps a second; pickled as the dataclass with its
    seven arrays a step cost 77 us to send and 58 us to receive, packed 61 and 44 us
    (benchmarks/bench_outcome_pipe.py). with_film False leaves out the film fields and
    grid coordinates (empty after unpacking) of a step whose film no sink sends; the
    deformation stays, since the node's StepJudge reads it for every step.
    """
    d = result.__dict__
    arrays = [d[n] if with_film or n in _ALWAYS_SENT else _NOT_SENT[n] for n in _ARRAY_NAMES]
    return (tuple(d[n] for n in _VALUE_NAMES), tuple(a.shape for a in arrays),
            np.concatenate([a.ravel() for a in arrays]))


def unpack_step_result(packed):
    """Rebuild the StepResult of pack_step_result; its arrays are views of the one buffer."""
    values, shapes, buf = packed
    d = dict(zip(_VALUE_NAMES, values))
    at = 0
    for name, shape in zip(_ARRAY_NAMES, shapes):
        size = math.prod(shape)
        d[name], at = buf[at:at + size].reshape(shape), at + size
    result = StepResult.__new__(StepResult)
    result.__dict__.update(d)
    return result
