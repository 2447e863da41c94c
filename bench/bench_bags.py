"""read_run against a plain read of the same bag (every message through the MCAP reader, in
log-time order), side by side, median of --runs: the cost of turning a bag into a RunResult.
The bag is the offline sequential run (28 s; the bench prints how many messages it holds).
Usage: python bench/bench_bags.py [--runs 3]
"""
import argparse
import statistics
import tempfile
import time

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_bag import write_run
from exo_rmrctc.io.run_reader import read_run


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = f'{tmp}/run.mcap'
        write_run(simulate(build_setup(load_config()), 'rmrctc'), bag)
        plain, run = [], []
        for _ in range(args.runs):
            t = time.perf_counter()
            n = sum(1 for _ in read_messages(bag))
            plain.append(time.perf_counter() - t)
            t = time.perf_counter()
            read_run(bag)
            run.append(time.perf_counter() - t)
    p, r = statistics.median(plain), statistics.median(run)
    print(f'{n} messages: plain read {p:.2f} s, read_run {r:.2f} s ({r / p:.2f}x; runs: '
          + ', '.join(f'{b / a:.2f}' for a, b in zip(plain, run)) + ')')


if __name__ == '__main__':
    main()
