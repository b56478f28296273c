"""Run the skirt solver over whole engine cycles, without ROS, and report per cycle."""

import json
import sys

from skirt_ros.core.config import ConfigError
from skirt_ros.core.elastic import make_compliance
from skirt_ros.core.pressure_model import CylinderPressureModel, PressureTrace
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.config_file import load_sim_config

TABLE_HEADER = (f"{'cycle':>5} {'fmep_pa':>10} {'mean_power_loss_w':>18} {'min_moft_m':>11} "
                f"{'max_hydrodynamic_pressure_pa':>29} {'periodic_residual':>18}")


def add_config_arguments(parser):
    """Add the configuration options every solver command shares (sim, bench, study)."""
    parser.add_argument('--config',
                        help='params file (default: the packaged config/skirt.yaml)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override one parameter, e.g. --set grid.n_axial=40 (repeatable)')
    parser.add_argument('--oil', help='oil.name, e.g. SAE-20, SAE-30, SAE-50')
    parser.add_argument('--rpm', type=float, help='engine.speed_rpm')
    parser.add_argument('--cf', type=float, help='contact.boundary_friction_coefficient')
    parser.add_argument('--rigid', action='store_true', help='elastic.enabled = false')
    parser.add_argument('--pressure-trace', metavar='CSV',
                        help='cylinder pressure CSV (crank angle deg, pressure Pa) '
                        'instead of the model')


def config_from_args(args):
    """Build the SimConfig from --config, --set and the shorthand flags (the flags win)."""
    overrides = list(args.set)
    for key, value in (('oil.name', args.oil), ('engine.speed_rpm', args.rpm),
                       ('contact.boundary_friction_coefficient', args.cf)):
        if value is not None:
            overrides.append(f'{key}={value}')
    if args.rigid:
        overrides.append('elastic.enabled=false')
    return load_sim_config(args.config, overrides)


def pressure_from_args(args, config):
    """Return the cylinder-pressure source: a CSV trace or the single-zone model."""
    if args.pressure_trace:
        return PressureTrace.from_csv(args.pressure_trace)
    return CylinderPressureModel(config.engine, config.pressure_model)


def make_simulation(config):
    """Build a Simulation with the compliance operator the configuration asks for."""
    el = config.elastic
    sim = Simulation(config)
    sim.compliance = make_compliance(
        sim.grid, enabled=el.enabled, youngs_modulus_pa=el.youngs_modulus_pa,
        poisson_ratio=el.poisson_ratio, wall_thickness_m=el.wall_thickness_m,
        matrix_path=el.matrix_path, rank=el.rank, cache_dir=el.cache_dir,
        pin_to_skirt_top_m=config.piston.pin_to_skirt_top_m)
    return sim


def add_arguments(parser):
    """Add the options of `skirt sim`."""
    add_config_arguments(parser)
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--cycles', type=int, help='run exactly N cycles')
    group.add_argument('--until-periodic', action='store_true',
                       help='run until the cycle is periodic (at most solver.max_cycles)')
    parser.add_argument('--json', metavar='PATH', help='write the results as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


class Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, steps_per_cycle, enabled=True):
        self.n, self.per_cycle, self.enabled = 0, steps_per_cycle, enabled and sys.stderr.isatty()

    def __call__(self, step):
        self.n += 1
        if self.enabled and self.n % 6 == 0:
            done = (self.n % self.per_cycle) / self.per_cycle
            bar = '#' * int(30 * done)
            sys.stderr.write(f'\r cycle {step.cycle:3d} [{bar:<30}] '
                             f'{step.crank_angle_deg:5.0f} deg')
            sys.stderr.flush()


def print_cycle(summary):
    """Print one row of the per-cycle table."""
    sys.stderr.write('\r' + ' ' * 60 + '\r')
    print(f'{summary.cycle:>5} {summary.fmep_pa:>10.1f} {summary.mean_power_loss_w:>18.3f} '
          f'{summary.min_moft_m:>11.3e} {summary.max_hydrodynamic_pressure_pa:>29.4e} '
          f'{summary.periodic_residual:>18.3e}', flush=True)


def run(args):
    """Run `skirt sim`; return the exit code."""
    try:
        config = config_from_args(args)
        pressure = pressure_from_args(args, config)
    except (ConfigError, ValueError, OSError) as err:
        print(f'skirt sim: {err}', file=sys.stderr)
        return 2
    sim = make_simulation(config)
    print(TABLE_HEADER)
    result = run_cycles(config, pressure, cycles=args.cycles,
                        until_periodic=args.until_periodic or args.cycles is None,
                        simulation=sim, on_step=Progress(config.solver.steps_per_cycle,
                                                         not args.quiet),
                        on_cycle=print_cycle)
    print(f'converged (periodic): {result.converged}; {result.steps_per_second:.1f} steps/s')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result.to_json_dict(), f, indent=1)
    return 0
