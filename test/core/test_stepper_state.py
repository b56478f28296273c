"""The stepper's one state: copied whole, and all that the next step depends on."""

import numpy as np

from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.stepper_state import copy_state, new_state, state_views_kernel
from skirt_ros.core.stepper_state import StepperState

# A coarse grid and 10 deg steps; the firing window gets 3 sub-steps, whose BDF2 error
# estimate is on (a tolerance it never exceeds) so that its points are part of the state.
COARSE = {'grid.n_axial': 10, 'grid.n_circumferential': 6, 'solver.step_deg': 10.0,
          'solver.time_error_tolerance': 1.0}


def test_copy_state_copies_every_field():
    """Random values in every field of one state reach the other, field by field."""
    rng = np.random.default_rng(1)
    source, target = new_state((10, 12), 2, 3), new_state((10, 12), 2, 3)
    for value in source[:-1]:
        value[...] = rng.random(value.shape) * 10 if value.dtype != bool else \
            rng.random(value.shape) > 0.5
    copy_state(source, target)
    for name in StepperState._fields[:-1]:
        np.testing.assert_array_equal(getattr(target, name), getattr(source, name),
                                      err_msg=name)
        assert getattr(target, name) is not getattr(source, name)


def test_the_fields_tile_the_buffers():
    """Every entry of the three buffers belongs to exactly one field, in both layouts."""
    for shape, n_lands, n_modes in (((10, 12), 2, 3), ((30, 16), 2, 0)):
        state = new_state(shape, n_lands, n_modes)
        owner = [np.full(b.shape, -1) for b in state.buffers]
        for index, value in enumerate(state[:-1]):
            if value.size == 0:      # the rigid skirt's mode amplitudes
                continue
            buffer = [k for k, b in enumerate(state.buffers) if np.shares_memory(value, b)]
            assert len(buffer) == 1, StepperState._fields[index]
            k = buffer[0]
            start = (value.__array_interface__['data'][0]
                     - state.buffers[k].__array_interface__['data'][0]) // value.itemsize
            part = owner[k][start:start + value.size]
            assert np.all(part == -1), StepperState._fields[index]   # no overlap
            part[:] = index
        for k, entries in enumerate(owner):
            assert np.all(entries >= 0), f'buffer {k}: entries of no field'
        # The compiled views are the same views: a value written through one is read by both.
        compiled = state_views_kernel(*state.buffers, shape[0], shape[1], n_lands, n_modes)
        for index, (mine, theirs) in enumerate(zip(state[:-1], compiled[:-1])):
            mine[...] = np.arange(mine.size).reshape(mine.shape) % 2 + index
            np.testing.assert_array_equal(theirs, mine)


def test_the_state_is_all_the_next_steps_depend_on():
    """A second stepper given the first's state (and angle) continues bit for bit alike."""
    cfg = SimConfig.from_flat(COARSE)
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    first, second = Simulation(cfg), Simulation(cfg)
    angles = [10.0 * k for k in range(72)]
    for phi in angles[:34]:                       # up to 330 deg, before the firing window
        first.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
    second.step(0.0, float(pressure.pressure_pa(0.0)), 1000.0)
    copy_state(first._state, second._state)
    second.crank_angle_deg, second._pressure_pa = first.crank_angle_deg, first._pressure_pa
    for phi in angles[34:52]:                     # through the firing window (3 sub-steps)
        a = first.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
        b = second.step(phi, float(pressure.pressure_pa(phi)), 1000.0)
        assert (a.eccentricity_top_m, a.eccentricity_bottom_m, a.friction_force_n,
                a.moft_m) == (b.eccentricity_top_m, b.eccentricity_bottom_m,
                              b.friction_force_n, b.moft_m)
        np.testing.assert_array_equal(a.hydrodynamic_pressure_pa, b.hydrodynamic_pressure_pa)
    assert first.step_error_m == second.step_error_m > 0.0
