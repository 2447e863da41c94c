"""The README's main job (`make demo`): the best end-to-end run the package offers.

Model summary, URDF, the gain report, offline runs of the sequential scenario under the
realistic conditions (its controller, rmrctc-observer, then the paper's Eq 54), and then the
scenario on the ROS 2 node graph (in one container process, lockstep sim time, recorded to
MCAP, localhost discovery on a domain of its own), reported from the bag, which equals the
first offline run. All into --out.
"""
import argparse
import os
import pathlib
import sys

from exo_rmrctc.cli import main as cli_main


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--out', default='out/demo', help='output folder')
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID') or 1 + os.getpid() % 100),
                        help='ROS_DOMAIN_ID of the graph (default: ROS_DOMAIN_ID if set, '
                             'else one of its own)')
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    # the demo's folder is its own: a second demo replaces the first's results
    (out / 'graph').mkdir(parents=True, exist_ok=True)
    steps = [['model', '--paper'],
             ['urdf', '--paper', '-o', str(out / 'leg.urdf')],
             ['gains', '--check'],
             ['controllers'],
             ['simulate', '--scenario', 'sequential', '--out', str(out / 'simulate')],
             ['simulate', '--scenario', 'sequential', '--controller', 'rmrctc',
              '--out', str(out / 'simulate_paper')],
             ['run', '--scenario', 'sequential', '--sim-time', '--domain-id',
              str(args.domain_id), '--bag', str(out / 'graph' / 'run.mcap'), '--force']]
    for step in steps:
        print(f'\n$ exo-rmrctc {" ".join(step)}', flush=True)
        code = cli_main(step)
        if code:
            return code
    return 0


if __name__ == '__main__':
    sys.exit(main())
