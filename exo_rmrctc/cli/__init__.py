"""`exo-rmrctc`: command-line entry point. Each subcommand is a thin shell over the core; each
module of this package adds the parsers of its group of commands."""
import argparse
import sys

from exo_rmrctc.cli import bags
from exo_rmrctc.cli import graph
from exo_rmrctc.cli import model
from exo_rmrctc.cli import offline
from exo_rmrctc.cli import operator

__all__ = ['main', 'build_parser']

GROUPS = (model, offline, graph, bags, operator)


def build_parser():
    parser = argparse.ArgumentParser(prog='exo-rmrctc', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True)
    for group in GROUPS:
        group.add_parsers(sub)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
