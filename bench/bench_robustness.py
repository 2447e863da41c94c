"""Wall time and peak memory of the whole robustness study.

Runs `exo-rmrctc robustness` (18 runs of the 28 s sequential scenario on 2 processes, plus
tables and histograms) as a child process --runs times; prints the median wall time and the
peak resident memory of the parent and of the largest worker.
Usage: python bench/bench_robustness.py [--runs 3]
"""
import argparse
import statistics
import subprocess
import sys
import tempfile
import time

CODE = """
import resource, sys
from exo_rmrctc.cli import main
code = main(['robustness', '--quiet', '--out', sys.argv[1]])
self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(f'MEM {self_kb} {child_kb}')
sys.exit(code)
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    walls, mems = [], []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            done = subprocess.run([sys.executable, '-c', CODE, out], capture_output=True,
                                  text=True, check=True)
            walls.append(time.perf_counter() - start)
        line = [x for x in done.stdout.splitlines() if x.startswith('MEM ')][-1]
        mems.append(tuple(int(v) / 1024 for v in line.split()[1:]))
    print(f'robustness study (18 runs x 28 s, 2 processes), {args.runs} runs: median wall '
          f'{statistics.median(walls):.1f} s (min {min(walls):.1f}, max {max(walls):.1f}); '
          f'target <= 60 s')
    print(f'peak RSS: parent {max(m[0] for m in mems):.0f} MiB, largest worker '
          f'{max(m[1] for m in mems):.0f} MiB')


if __name__ == '__main__':
    main()
