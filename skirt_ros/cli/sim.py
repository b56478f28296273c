"""Run the skirt solver over whole engine cycles, without ROS, and report per cycle."""

import argparse
import contextlib
import sys

from skirt_ros.cli.json_output import check_json_path, check_output_path, STDOUT, write_json
from skirt_ros.core.config import ConfigError
from skirt_ros.core.pressure_model import CylinderPressureModel, PressureTrace
from skirt_ros.core.pressure_model import trace_unit_warnings
from skirt_ros.core.runner import run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.sinks import Sink, SinkList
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


def pressure_from_args(args, config, command='sim'):
    """Return the cylinder-pressure source: a CSV trace (units checked) or the model."""
    if args.pressure_trace:
        trace = PressureTrace.from_csv(args.pressure_trace)
        for warning in trace_unit_warnings(trace):
            print(f'skirt {command}: warning: {warning}', file=sys.stderr)
        return trace
    return CylinderPressureModel(config.engine, config.pressure_model)


def load_case(args, command):
    """Return (config, pressure) from the shared options, or None after printing the error."""
    try:
        config = config_from_args(args)
        return config, pressure_from_args(args, config, command)
    except (ConfigError, ValueError, OSError) as err:
        print(f'skirt {command}: {err}', file=sys.stderr)
        return None


def add_arguments(parser):
    """Add the options of `skirt sim`."""
    add_config_arguments(parser)
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--cycles', type=_positive_int, help='run exactly N cycles (>= 1)')
    group.add_argument('--until-periodic', action='store_true',
                       help='run until the cycle is periodic (at most solver.max_cycles)')
    parser.add_argument('--json', metavar='PATH',
                        help="write the results as JSON ('-': to standard output; the table "
                        'then goes to standard error)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--rerun', default='off',
                        choices=('off', 'save', 'serve', 'connect', 'spawn'),
                        help='Rerun view: save to an .rrd, serve on loopback, connect, spawn')
    parser.add_argument('--rerun-target', default='',
                        help='.rrd path (save), URL (connect) or HOST[:GRPC[:WEB]] (serve)')
    parser.add_argument('--input', metavar='LOG.mcap',
                        help='run on the crank-angle and pressure inputs of an MCAP log '
                        '(or rosbag2 directory; the per-sample topics, crank-pressure '
                        'blocks or both) instead of the pressure model')
    parser.add_argument('--mcap', metavar='OUT.mcap',
                        help='with --input: write the topics the live node would publish')
    add_film_every_argument(parser, 'FilmField in --mcap and the film fields in --rerun')


def add_film_every_argument(parser, what):
    """Add --film-every-n-steps (the node's film_every_n_steps), which thins `what`."""
    parser.add_argument('--film-every-n-steps', type=_positive_int, default=1, metavar='N',
                        help=f'{what} every N steps (the scalars stay at every step)')


def integer_at_least(low):
    """Return an argparse type: an integer >= low, else a one-line usage error."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f'{text!r}: must be an integer >= {low}')
        return value
    return parse


_positive_int = integer_at_least(1)


def check_arguments(args):
    """Return the one-line reason why these options do not go together, or None."""
    if args.input:
        ignored = [flag for flag, given in (
            ('--cycles', args.cycles is not None), ('--until-periodic', args.until_periodic),
            ('--pressure-trace', args.pressure_trace)) if given]
        if ignored:
            return (f'--input runs on the recorded crank angle and pressure; '
                    f'{", ".join(ignored)} would be ignored: drop them')
    elif args.mcap:
        return '--mcap needs --input (a recorded log to run on)'
    if args.rerun_target and args.rerun == 'off':
        return '--rerun-target needs --rerun save, serve or connect'
    # Before the run, not after it: an output that cannot be written loses the run.
    return (check_output_path(args.mcap, '--mcap')
            or (check_output_path(args.rerun_target, '--rerun-target')
                if args.rerun == 'save' else None)
            or check_json_path(args.json))


class ConsoleSink(Sink):
    """The console: a one-line progress bar on stderr, one table row per cycle."""

    def __init__(self, steps_per_cycle, progress=True):
        """progress: draw the bar (only on a terminal)."""
        self.n, self.per_cycle = 0, steps_per_cycle
        self.progress = progress and sys.stderr.isatty()

    def on_step(self, result, stamp_ns=None, film=True):
        """Advance the progress bar."""
        self.n += 1
        if self.progress and self.n % 6 == 0:
            done = (self.n % self.per_cycle) / self.per_cycle
            bar = '#' * int(30 * done)
            sys.stderr.write(f'\r cycle {result.cycle:3d} [{bar:<30}] '
                             f'{result.crank_angle_deg:5.0f} deg')
            sys.stderr.flush()

    def on_cycle(self, summary, stamp_ns=None):
        """Print one row of the per-cycle table."""
        if sys.stderr.isatty():
            sys.stderr.write('\r' + ' ' * 60 + '\r')
        print(f'{summary.cycle:>5} {summary.fmep_pa:>10.1f} '
              f'{summary.mean_power_loss_w:>18.3f} {summary.min_moft_m:>11.3e} '
              f'{summary.max_hydrodynamic_pressure_pa:>29.4e} '
              f'{summary.periodic_residual:>18.3e}', flush=True)


def run(args):
    """Run `skirt sim`; return the exit code."""
    problem = check_arguments(args)
    if problem:
        print(f'skirt sim: {problem}', file=sys.stderr)
        return 2
    # With --json -, standard output is the JSON's: everything else goes to stderr.
    table_out = sys.stderr if args.json == STDOUT else sys.stdout
    with contextlib.redirect_stdout(table_out):
        rc, result = _run(args)
    # A failed run's JSON is written too: it holds the cycles up to the failure.
    if result is not None and args.json:
        write_json(args.json, result.to_json_dict())
    return rc


def _run(args):
    """Run the case; return (exit code, RunResult or None)."""
    case = load_case(args, 'sim')
    if case is None:
        return 2, None
    config, pressure = case
    if args.input:      # a log without inputs is told before the model is built
        from skirt_ros.io import mcap_read, offline
        try:
            offline.input_topics(args.input)
        except (OSError, mcap_read.McapReadError) as err:
            print(f'skirt sim: --input {args.input}: {err}', file=sys.stderr)
            return 2, None
    sim = Simulation.from_config(config)
    rerun = None
    if args.rerun != 'off':
        from skirt_ros.io.rerun_sink import RerunSink
        try:
            rerun = RerunSink.from_mode(args.rerun, args.rerun_target)
        except (ValueError, OSError) as err:
            print(f'skirt sim: --rerun {args.rerun}: {err}', file=sys.stderr)
            return 2, None
    sinks = [ConsoleSink(config.solver.steps_per_cycle, not args.quiet), rerun]
    print(f'skirt model: {sim.skirt_description}')
    print(TABLE_HEADER)
    try:
        if args.input:
            rc = _run_on_log(args, sim, sinks)
            if rerun is not None and rc == 0:
                rerun.serve_until_interrupted()   # --rerun serve: until Ctrl-C
            return rc, None
        result = run_cycles(config, pressure, cycles=args.cycles,
                            until_periodic=args.until_periodic or args.cycles is None,
                            simulation=sim,
                            sinks=SinkList(sinks, film_every_n_steps=args.film_every_n_steps))
        if rerun is not None:
            rerun.serve_until_interrupted()   # --rerun serve: until Ctrl-C
    finally:
        if rerun is not None:
            rerun.close()
    print(f'converged (periodic): {result.converged}; {result.steps_per_second:.1f} steps/s')
    return _exit_code(result, until_periodic=args.until_periodic or args.cycles is None), result


def _exit_code(result, until_periodic):
    """Return 1 with a one-line reason when the run failed or did not become periodic."""
    if result.failure_reason:
        print(f'skirt sim: failed after {len(result.cycles)} cycles: {result.failure_reason}',
              file=sys.stderr)
        return 1
    if until_periodic and not result.converged:
        last = result.cycles[-1].periodic_residual if result.cycles else float('nan')
        print(f'skirt sim: not periodic within {len(result.cycles)} cycles (residual '
              f'{last:.3g} of the clearance, tolerance solver.periodic_tolerance)',
              file=sys.stderr)
        return 1
    return 0


def _run_on_log(args, sim, sinks):
    """Drive the solver with a log's inputs through the node's stepping logic."""
    from skirt_ros.io import mcap_read, offline
    try:
        for line in mcap_read.unfinished_warnings(args.input):
            print(f'skirt sim: warning: --input {line}', file=sys.stderr)
        n = offline.run_offline(sim, args.input, args.mcap, sinks=sinks,
                                film_every_n_steps=args.film_every_n_steps)
    except (OSError, RuntimeError, ValueError) as err:
        print(f'skirt sim: --input {args.input}: {err}', file=sys.stderr)
        return 2
    print(f'{n} steps from {args.input}' + (f'; outputs in {args.mcap}' if args.mcap else ''))
    return 0
