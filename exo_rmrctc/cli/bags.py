"""`report` and `recover`: any bag of this package."""
from exo_rmrctc.cli.args import mcap_file
from exo_rmrctc.cli.args import new_file
from exo_rmrctc.cli.common import print_coverage
from exo_rmrctc.cli.common import print_joint_table
from exo_rmrctc.cli.common import print_loops


def cmd_report(args):
    import pathlib

    from exo_rmrctc.analysis.report import report
    out = args.out or str(pathlib.Path(args.bag).with_suffix(''))
    data, diag = report(args.bag, out, with_figures=not args.no_figures)
    print(f'wrote {out}/summary.json' + ('' if args.no_figures else ' and figures'))
    print_joint_table(data)
    print_loops(diag)
    print_coverage(data)
    return 0


def cmd_recover(args):
    from exo_rmrctc.io.mcap_ros2 import recover
    n = recover(args.bag, args.out)
    print(f'wrote {args.out}: {n} messages recovered from {args.bag}')
    return 0


def add_parsers(sub):
    p = sub.add_parser('report', help='summary.json, figures and loop statistics of a bag')
    p.add_argument('bag', type=mcap_file('BAG'))
    p.add_argument('--out', help='folder for summary.json and the figures (default: beside '
                   'the bag, named as the bag without .mcap, where run writes its report)')
    p.add_argument('--no-figures', action='store_true')
    p.set_defaults(func=cmd_report)
    p = sub.add_parser('recover', help='rewrite a bag whose recorder was killed as a complete '
                       'MCAP (every message up to the last complete chunk)')
    p.add_argument('bag', type=mcap_file('BAG'))
    p.add_argument('out', type=new_file('OUT'))
    p.set_defaults(func=cmd_recover)
