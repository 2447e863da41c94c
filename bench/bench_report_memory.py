"""Peak memory and time of `exo-rmrctc report` against the length of the bag: offline runs of
--lengths seconds (the sequential scenario, then its last pose held), each reported in a
process of its own, its peak resident memory taken from the kernel's account of it (wait4).
Prints, per length, the bag's size, the report's peak RSS and wall time, and the growth per
minute of bag between the shortest and the longest.
Usage: python bench/bench_report_memory.py [--lengths 60,300,600]
"""
import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

CLI = [sys.executable, '-m', 'exo_rmrctc.cli']


def _peak(argv):
    """(peak RSS MiB, wall s) of one command line, run in a child process of its own."""
    start = time.perf_counter()
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _pid, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f'{" ".join(argv)} failed: {child.stderr.read().decode()}')
    return usage.ru_maxrss / 1024.0, wall            # ru_maxrss: KiB on Linux


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--lengths', default='60,300,600',
                        help='bag lengths, s of the run, comma-separated')
    args = parser.parse_args()
    lengths = [float(x) for x in args.lengths.split(',')]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for length in lengths:
            out = pathlib.Path(tmp) / f'run{length:g}'
            subprocess.run(CLI + ['simulate', '--duration', f'{length:g}', '--no-figures',
                                  '--out', str(out)], check=True, capture_output=True)
            bag = out / 'run.mcap'
            peak, wall = _peak(CLI + ['report', str(bag), '--no-figures', '--out',
                                      str(out / 'report')])
            rows.append((length, bag.stat().st_size / 2 ** 20, peak, wall))
            print(f'{length:6g} s of run: bag {rows[-1][1]:7.1f} MiB, report peak RSS '
                  f'{peak:7.0f} MiB in {wall:6.1f} s', flush=True)
    (l0, _b0, p0, t0), (l1, _b1, p1, t1) = rows[0], rows[-1]
    if l1 > l0:
        minutes = (l1 - l0) / 60.0
        print(f'growth: {(p1 - p0) / minutes:.1f} MiB and {(t1 - t0) / minutes:.2f} s of '
              'report per minute of bag')


if __name__ == '__main__':
    main()
