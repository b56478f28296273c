"""The `skirt` command: one entry point, one module per subcommand."""

import argparse
import importlib
import sys

from skirt_ros.core.config import ConfigError

# name -> one-line help; each module skirt_ros.cli.<name> has add_arguments(parser) and run(args).
SUBCOMMANDS = {
    'sim': 'run the solver over whole engine cycles',
    'bench': 'measure steps per second and the real-time factor',
    'convergence': 'grid and time-step convergence table',
    'demo': 'virtual engine + solver node as two ROS processes',
    'replay': 'publish the input topics of an MCAP log',
    'study': "the paper's study: oils, Stribeck curve, FMEP against C_f",
}


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message):
        """Print 'PROG: MESSAGE (see PROG --help)' and exit with 2."""
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def build_parser():
    """Build the argument parser with every subcommand that is installed."""
    parser = OneLineErrorParser(prog='skirt', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, help_text in SUBCOMMANDS.items():
        try:
            module = importlib.import_module(f'skirt_ros.cli.{name}')
        except ModuleNotFoundError as exc:
            if exc.name != f'skirt_ros.cli.{name}':
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None):
    """Parse the command line and run the subcommand; return its exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except ConfigError as err:
        # A value valid on its own that the model built from it refuses (more load
        # modes than a design's training loads carry): one line, as for any config error.
        print(f'skirt {args.command}: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
