"""Microseconds per call of the leg's dynamics, median of several runs.

Also the same kernels with numba's JIT disabled (plain Python, run in a subprocess), the
measured reason for the numba dependency (docs/dependencies.md).
Usage: python bench/bench_dynamics.py [--runs 7]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from exo_rmrctc.core import LowerLimbModel
from exo_rmrctc.core import Subject


def per_call_us(fn, calls):
    fn()
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e6


def measure(runs, calls):
    model = LowerLimbModel(Subject.paper())
    rng = np.random.default_rng(0)
    q, qd, tau = rng.uniform(-0.5, 0.5, 7), rng.uniform(-1, 1, 7), rng.uniform(-5, 5, 7)
    cases = {
        'mass_matrix': lambda: model.mass_matrix(q),
        'coriolis': lambda: model.coriolis(q, qd),
        'gravity': lambda: model.gravity(q),
        'inverse_dynamics': lambda: model.inverse_dynamics(q, qd, tau),
        'forward_dynamics': lambda: model.forward_dynamics(q, qd, tau),
    }
    return {name: statistics.median(per_call_us(fn, calls) for _ in range(runs))
            for name, fn in cases.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=7)
    parser.add_argument('--calls', type=int, default=20000)
    parser.add_argument('--json', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    result = measure(args.runs, args.calls)
    if args.json:
        print(json.dumps(result))
        return
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    plain = json.loads(subprocess.run(
        [sys.executable, __file__, '--json', '--runs', '3', '--calls', '300'],
        env=env, capture_output=True, text=True, check=True).stdout)
    print(f'dynamics per call, median of {args.runs} runs x {args.calls} calls (us)')
    print(f'{"function":18s} {"numba":>9s} {"plain python":>13s} {"ratio":>7s}')
    for name, us in result.items():
        print(f'{name:18s} {us:9.2f} {plain[name]:13.1f} {plain[name] / us:7.0f}x')
    target = 20.0
    verdict = 'meets' if result['forward_dynamics'] <= target else 'MISSES'
    print(f'forward_dynamics {result["forward_dynamics"]:.2f} us: {verdict} the {target:g} us '
          'target')


if __name__ == '__main__':
    main()
