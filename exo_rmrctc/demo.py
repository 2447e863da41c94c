"""The README's main job (`make demo`): the best end-to-end run the package offers.

Model summary, URDF, the gain report, and an offline RMRCTC run of the sequential scenario
with its MCAP bag, summary.json and figures, all into --out.
"""
import argparse
import pathlib
import sys

from exo_rmrctc.cli import main as cli_main


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--out', default='out/demo', help='output folder')
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    steps = [['model', '--paper'],
             ['urdf', '--paper', '-o', str(out / 'leg.urdf')],
             ['gains', '--check'],
             ['simulate', '--scenario', 'sequential', '--controller', 'rmrctc',
              '--out', str(out / 'simulate')]]
    for step in steps:
        print(f'\n$ exo-rmrctc {" ".join(step)}', flush=True)
        code = cli_main(step)
        if code:
            return code
    return 0


if __name__ == '__main__':
    sys.exit(main())
