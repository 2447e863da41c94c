"""`exo-rmrctc`: command-line entry point. Each subcommand is a thin shell over the core; each
module of this package adds the parsers of its group of commands."""
import errno
import sys

from exo_rmrctc.cli import bags
from exo_rmrctc.cli import model
from exo_rmrctc.cli import offline
from exo_rmrctc.cli import operator
from exo_rmrctc.cli import run
from exo_rmrctc.cli import view
from exo_rmrctc.cli.args import Parser

__all__ = ['main', 'build_parser']

GROUPS = (model, offline, run, bags, operator, view)

DESCRIPTION = ('The tools of exo_rmrctc, the Realistic Model Reference Computed Torque '
               'Controller of a 7-DOF lower-limb exoskeleton: the leg and its loops, offline '
               "runs and studies, the ROS 2 node graph, its bags, and the operator's commands. "
               '`exo-rmrctc COMMAND --help` says what a command does, with examples; '
               'docs/getting-started.md is the way in.')
EPILOG = """a first hour:
  exo-rmrctc simulate --scenario sequential --out out/seq
  exo-rmrctc compare
  exo-rmrctc run --scenario sequential --sim-time --bag out/r1.mcap
  exo-rmrctc view out/r1.mcap

exit codes: 0 done, 1 a run that failed while working, 2 bad input (one error: line)"""


def _version():
    """The installed package's version (setup.py, package.xml)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version
    try:
        return version('exo_rmrctc')
    except PackageNotFoundError:             # a source tree on sys.path, not installed
        return 'unknown (not installed)'


def build_parser():
    parser = Parser(prog='exo-rmrctc', description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument('--version', action='version', version=f'%(prog)s {_version()}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND',
                                title='commands')
    for group in GROUPS:
        group.add_parsers(sub)
    return parser


# errno of an OSError that is the machine's, met while working (a full disk, a lost mount, a
# folder made read-only under a run), not a path the user gave that cannot be read
_FAILED_WHILE_WORKING = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.ENODEV,
                         errno.ESTALE, errno.ENXIO}


def main(argv=None):
    """The command's exit code: 0 done, 1 a run or a file that failed while working (a full
    disk, a graph not connected, a torn bag), 2 bad input (one `error:` line naming it, an
    argument's included)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:            # argparse: 2 for a bad argument, 0 for --help
        return exc.code
    try:
        return args.func(args)
    except (TimeoutError, RuntimeError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        where = f'{exc.filename}: ' if exc.filename else ''
        print(f'error: {where}{exc.strerror or exc}', file=sys.stderr)
        return 1 if exc.errno in _FAILED_WHILE_WORKING else 2
