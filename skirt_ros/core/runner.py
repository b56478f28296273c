"""Whole-cycle runs of a Simulation on a cylinder-pressure model or trace (no ROS)."""

from dataclasses import dataclass, field
import time

import numpy as np

from skirt_ros.core.simulation import Simulation

# Per-step arrays of the last cycle that a run reports (names of StepResult fields).
LAST_CYCLE_KEYS = ('crank_angle_deg', 'friction_force_n', 'power_loss_w', 'moft_m',
                   'max_hydrodynamic_pressure_pa', 'eccentricity_top_m',
                   'eccentricity_bottom_m', 'viscosity_pa_s', 'oil_temperature_c')
# Cycles in a row with failed steps, or failed steps in all, after which a run stops: the
# stepper then finds no physical state of the design (and each failed step costs ~1000
# Newton iterations of recovery).
MAX_BAD_CYCLES = 2
MAX_FAILED_STEPS = 12
CYCLE_KEYS = ('cycle', 'fmep_pa', 'mean_power_loss_w', 'friction_work_j', 'min_moft_m',
              'max_hydrodynamic_pressure_pa', 'max_contact_pressure_pa', 'periodic_residual')


@dataclass
class RunResult:
    """Cycle summaries of a run and the steps of its last cycle."""

    converged: bool
    steps_per_second: float
    cycles: list = field(default_factory=list)
    last_cycle: list = field(default_factory=list)
    # Why the run failed ('' when its last cycle is valid): its last cycle had steps whose
    # recovery failed, or friction work that is not positive (Simulation.close_cycle).
    failure_reason: str = ''
    failed_steps: int = 0
    skirt_model: str = ''       # the skirt model stepped (Simulation.skirt_description)

    def to_json_dict(self):
        """Return the JSON layout of `skirt sim --json` (NaN becomes null)."""
        def clean(v):
            v = float(v)
            return None if not np.isfinite(v) else v
        return {
            'converged': bool(self.converged),
            'failure_reason': self.failure_reason,
            'failed_steps': int(self.failed_steps),
            'skirt_model': self.skirt_model,
            'steps_per_second': self.steps_per_second,
            'cycles': [{k: (int(c.cycle) if k == 'cycle' else clean(getattr(c, k)))
                        for k in CYCLE_KEYS} | {'periodic': bool(c.periodic)}
                       for c in self.cycles],
            'last_cycle': {k: [clean(getattr(s, k)) for s in self.last_cycle]
                           for k in LAST_CYCLE_KEYS},
        }


def run_cycles(config, pressure, *, cycles=None, until_periodic=False, speed_rpm=None,
               simulation=None, sinks=None):
    """
    Run whole cycles of 720 deg at constant speed; stop after `cycles` or once periodic.

    pressure has pressure_pa(crank_angle_deg); until_periodic stops at the first
    cycle whose periodic flag is set, or after solver.max_cycles. The run also
    stops after MAX_BAD_CYCLES cycles in a row that went bad, or MAX_FAILED_STEPS
    failed steps (the cycle then closes where it stopped): the stepper finds no
    physical solution of the design. A bad cycle is never periodic
    (Simulation.close_cycle), so a converged run ends on a valid cycle.
    sinks (a SinkList, core/sinks.py) receives every step and cycle summary.
    """
    sim = simulation or Simulation.from_config(config)
    speed = float(speed_rpm or config.engine.speed_rpm)
    n_steps = config.solver.steps_per_cycle
    step_deg = config.solver.step_deg
    max_cycles = cycles if cycles is not None else config.solver.max_cycles
    result = RunResult(converged=False, steps_per_second=0.0,
                       skirt_model=sim.skirt_description)
    t0, n_done = time.perf_counter(), 0
    current = []
    bad_in_a_row = 0
    for cycle in range(max_cycles):
        current = []
        for k in range(n_steps):
            phi = k * step_deg
            step = sim.step(phi, float(pressure.pressure_pa(phi)), speed)
            current.append(step)
            n_done += 1
            if sinks is not None:
                sinks.on_step(step)
            if sim.failed_steps >= MAX_FAILED_STEPS:
                break
        # The cycle closes when the next step wraps; step to 720 = 0 of the next cycle.
        sim.close_cycle()
        summary = sim.pop_cycle_summary()
        if summary is not None:
            result.cycles.append(summary)
            if sinks is not None:
                sinks.on_cycle(summary)
            result.failure_reason = sim.cycle_failure_reason
            if until_periodic and summary.periodic:
                result.converged = True
                break
            bad_in_a_row = bad_in_a_row + 1 if result.failure_reason else 0
            if bad_in_a_row >= MAX_BAD_CYCLES or sim.failed_steps >= MAX_FAILED_STEPS:
                break
    else:
        result.converged = bool(result.cycles and result.cycles[-1].periodic)
    result.failed_steps = sim.failed_steps
    result.last_cycle = current
    wall = time.perf_counter() - t0
    result.steps_per_second = n_done / wall if wall > 0 else float('inf')
    return result
