"""Wall time and memory of the robustness study, and Monte Carlo throughput.

1. `exo-rmrctc robustness` over both scenarios (every sweep: Table 6's weights and heights,
   payload, friction scale, delay; the realistic set) as a child process --runs times:
   median wall time, peak resident memory of the parent and of the largest worker.
2. Monte Carlo: --samples samples (both scenarios each) on 2 local processes and on a Dask
   LocalCluster of 2 single-threaded worker processes (with Dask's profiler on, its default,
   and off), one after the other in one run: samples per second each, and the time 1000
   samples would take at that rate.
Usage: python bench/bench_robustness.py [--runs 3] [--samples 20]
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


def study(runs):
    walls, mems = [], []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            done = subprocess.run([sys.executable, '-c', CODE, out], capture_output=True,
                                  text=True, check=True)
            walls.append(time.perf_counter() - start)
        line = [x for x in done.stdout.splitlines() if x.startswith('MEM ')][-1]
        mems.append(tuple(int(v) / 1024 for v in line.split()[1:]))
    print(f'robustness study, both scenarios (every sweep), {runs} runs: median wall '
          f'{statistics.median(walls):.1f} s (min {min(walls):.1f}, max {max(walls):.1f}); '
          f'target <= 60 s')
    print(f'peak RSS: parent {max(m[0] for m in mems):.0f} MiB, largest worker '
          f'{max(m[1] for m in mems):.0f} MiB')


def monte_carlo(samples):
    import dask
    from distributed import LocalCluster

    from exo_rmrctc.analysis import monte_carlo
    from exo_rmrctc.config import packaged
    path = packaged('realistic.yaml')
    rates = {}
    with tempfile.TemporaryDirectory() as out:
        monte_carlo.monte_carlo(f'{out}/warm.jsonl', 2, path, processes=2, progress=False,
                               duration=0.2)
        start = time.perf_counter()
        monte_carlo.monte_carlo(f'{out}/local.jsonl', samples, path, processes=2,
                               progress=False)
        rates['local processes'] = samples / (time.perf_counter() - start)
        for profile in (True, False):
            # Dask's statistical profiler samples every worker thread's stack every 10 ms
            with dask.config.set({'distributed.worker.profile.enabled': profile}), \
                    LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address=None) as cluster:
                address = cluster.scheduler_address
                monte_carlo.monte_carlo(f'{out}/warm_dask{profile}.jsonl', 2, path,
                                       scheduler=address, progress=False, duration=0.2)
                start = time.perf_counter()
                monte_carlo.monte_carlo(f'{out}/dask{profile}.jsonl', samples, path,
                                       scheduler=address, progress=False)
                name = 'Dask LocalCluster, profiler ' + ('on (default)' if profile else 'off')
                rates[name] = samples / (time.perf_counter() - start)
    for name, rate in rates.items():
        print(f'Monte Carlo on {name} (2 workers): {rate:.3f} samples/s; 1000 samples in '
              f'{1000 / rate / 60:.1f} min (target <= 10 min)')


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--samples', type=int, default=20)
    args = parser.parse_args()
    if args.runs:
        study(args.runs)
    monte_carlo(args.samples)


if __name__ == '__main__':
    main()
