"""
The stepper's one state: preallocated arrays that the compiled sub-steps read and update in place.

Everything a crank step changes and a rejected try must undo lives here, so
that redoing a step is one compiled copy (copy_state) and the kernel returns
only scalars. Scalars are arrays of one entry, since a tuple's fields cannot
change in place. Shapes: grid = (n_axial, n_lands * n_circumferential).
All fields are views into three flat buffers (floats, flags, counts): the
kernel takes those three arrays and rebuilds the views (state_views), since
numba unboxes a namedtuple of 19 arrays in about 6 us and three arrays in 1.
"""

from collections import namedtuple

from numba import njit
import numpy as np

StepperState = namedtuple('StepperState', [
    'e_m',                 # (2,) eccentricities e_t, e_b [m]
    'e_rate_m_s',          # (2,) their rates [m/s]
    'content_m',           # grid: oil content r = fill * h of every node [m]
    'amplitudes_m',        # (n_modes,) elastic mode amplitudes [m] (none: rigid skirt)
    'amplitudes_before_m',  # (n_modes,) the amplitudes of the sub-step before
    'elastic_m',           # grid: deformation, sum of amplitude times mode shape [m]
    'cavitated',           # (n_lands, n_axial, n_circumferential): the cavitated sets
    'e_before_m',          # (2,) e of the sub-step before, for BDF2
    'e_rate_before_m_s',   # (2,) its rates
    'content_before_m',    # grid: its oil content
    'dt_before_s',         # (1,) its length; 0 before the first (then backward Euler)
    'field_pressure_pa',   # (2, *grid): pressure of the last two sub-steps, latest last
    'field_fill',          # (2, *grid): their fill fractions
    'field_dt_s',          # (2,): their lengths
    'n_fields',            # (1,) how many of the two are set (they predict the sets)
    'e_points_m',          # (4, 2): e after the last sub-steps of one length, oldest first
    'points_dt_s',         # (1,) that length
    'n_points',            # (1,) how many points are set (Milne's estimate needs 4)
    'step_error_m',        # (1,) the last estimate of the BDF2 error in e [m]
    'buffers',             # (floats, flags, counts): the flat arrays all of the above view
])


def buffer_sizes(shape, n_lands, n_modes):
    """Return the lengths of the (floats, flags, counts) buffers of a state (state_views)."""
    nodes = shape[0] * shape[1]
    # e, rates and their values before (2 each); content, elastic, content before; the
    # two fields of pressure and fill; amplitudes now and before; the 13 scalars of history.
    return 2 * 4 + 3 * nodes + 2 * 2 * nodes + 2 * n_modes + 1 + 2 + 8 + 1 + 1, nodes, 2


def state_views(floats, flags, counts, n_s, n_all, n_lands, n_modes):
    """
    Return the StepperState whose fields view the buffers (floats, flags, counts).

    The layout, in the field order of StepperState, is buffer_sizes'. Plain
    Python as well as compiled (state_views_kernel), from one source.
    """
    nodes = n_s * n_all
    grid = (n_s, n_all)
    i = 0
    e_m = floats[i:i + 2]
    i += 2
    e_rate_m_s = floats[i:i + 2]
    i += 2
    content_m = floats[i:i + nodes].reshape(grid)
    i += nodes
    amplitudes_m = floats[i:i + n_modes]
    i += n_modes
    amplitudes_before_m = floats[i:i + n_modes]
    i += n_modes
    elastic_m = floats[i:i + nodes].reshape(grid)
    i += nodes
    e_before_m = floats[i:i + 2]
    i += 2
    e_rate_before_m_s = floats[i:i + 2]
    i += 2
    content_before_m = floats[i:i + nodes].reshape(grid)
    i += nodes
    dt_before_s = floats[i:i + 1]
    i += 1
    field_pressure_pa = floats[i:i + 2 * nodes].reshape((2, n_s, n_all))
    i += 2 * nodes
    field_fill = floats[i:i + 2 * nodes].reshape((2, n_s, n_all))
    i += 2 * nodes
    field_dt_s = floats[i:i + 2]
    i += 2
    e_points_m = floats[i:i + 8].reshape((4, 2))
    i += 8
    points_dt_s = floats[i:i + 1]
    i += 1
    step_error_m = floats[i:i + 1]
    cavitated = flags.reshape((n_lands, n_s, n_all // n_lands))
    return StepperState(
        e_m, e_rate_m_s, content_m, amplitudes_m, amplitudes_before_m, elastic_m, cavitated,
        e_before_m, e_rate_before_m_s, content_before_m, dt_before_s, field_pressure_pa,
        field_fill, field_dt_s, counts[0:1], e_points_m, points_dt_s, counts[1:2],
        step_error_m, (floats, flags, counts))


state_views_kernel = njit(cache=True, nogil=True)(state_views)


def new_state(shape, n_lands, n_modes):
    """Return a StepperState at rest (centred piston, no history) for a grid of shape."""
    n_floats, n_flags, n_counts = buffer_sizes(shape, n_lands, n_modes)
    state = state_views(np.zeros(n_floats), np.zeros(n_flags, dtype=np.bool_),
                        np.zeros(n_counts, dtype=np.int64), shape[0], shape[1], n_lands,
                        n_modes)
    state.field_dt_s[:] = 1.0
    return state


def copy_state(source, target):
    """Copy every array of one StepperState into another of the same shapes (from Python)."""
    copy_buffers(source.buffers, target.buffers)


@njit(cache=True, nogil=True)
def copy_buffers(source, target):
    """Copy a state's (floats, flags, counts) buffers into another's."""
    target[0][:] = source[0]
    target[1][:] = source[1]
    target[2][:] = source[2]


@njit(cache=True, nogil=True)
def forget_history(state):
    """Drop the BDF2 history, the set predictions and the error points (backward Euler next)."""
    state.dt_before_s[0] = 0.0
    state.n_fields[0] = 0
    state.n_points[0] = 0
