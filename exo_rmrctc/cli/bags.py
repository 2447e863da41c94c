"""`report` and `recover`: any bag of this package."""
from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import mcap_file
from exo_rmrctc.cli.args import new_file
from exo_rmrctc.cli.common import add_partial_arg
from exo_rmrctc.cli.common import opened_bag
from exo_rmrctc.cli.common import print_coverage
from exo_rmrctc.cli.common import print_joint_table
from exo_rmrctc.cli.common import print_loops


def cmd_report(args):
    import pathlib

    from exo_rmrctc.analysis.report import report
    out = args.out or str(pathlib.Path(args.bag).with_suffix(''))
    code, damage = opened_bag(args.bag, args.partial)
    data, diag = report(args.bag, out, with_figures=not args.no_figures, damage=damage)
    print(f'wrote {out}/summary.json' + ('' if args.no_figures else ' and figures'))
    print_joint_table(data)
    print_loops(diag)
    print_coverage(data)
    return code


def cmd_recover(args):
    """Rewrite what a bag holds as a whole bag; exit 1, writing nothing, when it holds no
    readable message."""
    from exo_rmrctc.io.mcap_ros2 import recover
    opened_bag(args.bag, partial=True)
    n = recover(args.bag, args.out)
    print(f'wrote {args.out}: {n} messages recovered from {args.bag}')
    return 0


def add_parsers(sub):
    p = add_command(
        sub, 'report', 'summary.json, figures and loop statistics of a bag',
        ['exo-rmrctc report out/r1.mcap', 'exo-rmrctc report out/r1.mcap --out out/r1_again'],
        description='The report `run` writes, from any bag of this package (a graph run, an '
        'offline run, a recovered bag): summary.json (errors and torque quality per joint), '
        "diagnostics.json (each node's loop statistics), the figures, and the same tables on "
        'the terminal.')
    p.add_argument('bag', type=mcap_file('BAG'), help='the bag (.mcap)')
    p.add_argument('--out', help='folder for summary.json and the figures (default: beside '
                   'the bag, named as the bag without .mcap, where run writes its report)')
    p.add_argument('--no-figures', action='store_true', help='write no figures')
    add_partial_arg(p)
    p.set_defaults(func=cmd_report)
    p = add_command(
        sub, 'recover', 'rewrite a bag whose recorder was killed as a complete MCAP (every '
        'message up to the last complete chunk)',
        ['exo-rmrctc recover out/r1.mcap out/r1_recovered.mcap'],
        description='A bag whose recorder died (a killed process, a full disk, a power cut) '
        'has no summary and is torn at its end: its messages up to the last complete chunk, '
        'and those of a corrupted one outside its bad chunks, rewritten into a new, complete '
        'bag that every reader opens (docs/bags.md). Exit 1 when it holds no readable '
        'message.')
    p.add_argument('bag', type=mcap_file('BAG'), help='the damaged bag')
    p.add_argument('out', type=new_file('OUT'), help='the bag to write')
    p.set_defaults(func=cmd_recover)
