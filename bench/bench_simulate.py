"""Offline simulator speed and each controller's own computation.

Prints: simulated seconds per wall second of one RMRCTC run with friction (median of --runs),
for omega_brk 0.1 and 0.01 rad/s; the realistic set's speed against the same file with its
encoder and delay off, and the compiled loop against each step driven from Python, all
interleaved; and, side by side in one process, the wall time each controller spends per
simulated second on its own work (not the plant's; timed in the stepped loop), with its rate
of dynamics evaluations. Beside the speed of each timed run of RMRCTC, its torque command's
largest step, p99 step and RMS above about 20 Hz per joint after the first 0.5 s
(analysis.metrics.torque_quality), which a faster loop must not make worse.
Usage: python bench/bench_simulate.py [--runs 5]
"""
import argparse
import pathlib
import statistics
import time

from exo_rmrctc.analysis.metrics import TORQUE_AFTER_S
from exo_rmrctc.analysis.metrics import TORQUE_KEYS
from exo_rmrctc.analysis.metrics import torque_quality
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


def torque_line(result):
    """The torque figures of a run, per joint, on one indented line."""
    q = torque_quality(result)
    cells = ', '.join(f'{name} ' + '/'.join(f'{q[key][j]:.3g}' for key in TORQUE_KEYS)
                      for j, name in enumerate(result.joint_names))
    return (f'    torque after {TORQUE_AFTER_S:g} s, largest step/p99 step/RMS above about '
            f'20 Hz, N m: {cells}')


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=5)
    args = parser.parse_args()
    print(f'offline RMRCTC, sequential scenario (28 s), median of {args.runs} runs')
    for omega in (0.1, 0.01):
        setup = build_setup(load_config(overrides={'/**': {'friction_omega_brk': omega}}))
        simulate(setup, 'rmrctc', duration=0.1)               # compile / load kernels
        speeds = []
        for _ in range(args.runs):
            start = time.perf_counter()
            result = simulate(setup, 'rmrctc')
            speeds.append(result.duration / (time.perf_counter() - start))
        print(f'  omega_brk {omega:5.2f} rad/s: {statistics.median(speeds):6.1f} simulated s '
              f'per wall s (min {min(speeds):.1f}, max {max(speeds):.1f}); plant substeps '
              f'<= {result.meta["plant_max_substeps"]}')
        print(torque_line(result))
    realistic = str(pathlib.Path(__file__).resolve().parents[1] / 'config' / 'realistic.yaml')
    variants = {'realistic set': ({}, True),
                'without its encoder and delay': ({
                    'plant_simulator': {'encoder_bits': 0, 'delay_periods': 0},
                    '/**': {'velocity_filter_hz': 0.0}}, True),
                'stepped from Python': ({}, False)}
    setups = {name: (build_setup(load_config(realistic, ov)), compiled)
              for name, (ov, compiled) in variants.items()}
    speeds = {name: [] for name in setups}
    last = {}
    for setup, compiled in setups.values():
        simulate(setup, 'rmrctc', duration=0.1, compiled=compiled)
    for _ in range(args.runs):
        for name, (setup, compiled) in setups.items():
            start = time.perf_counter()
            last[name] = simulate(setup, 'rmrctc', compiled=compiled)
            speeds[name].append(last[name].duration / (time.perf_counter() - start))
    med = {name: statistics.median(v) for name, v in speeds.items()}
    base = med['realistic set']
    print(f'offline RMRCTC, sequential, config/realistic.yaml, median of {args.runs} interleaved '
          f'runs: {base:.1f} simulated s per wall s; '
          f'{med["without its encoder and delay"]:.1f} without its encoder and delay '
          f'({med["without its encoder and delay"] / base:.2f}x); '
          f'{med["stepped from Python"]:.1f} stepped from Python '
          f'(compiled {base / med["stepped from Python"]:.2f}x faster)')
    for name, result in last.items():
        print(f'  {name}:')
        print(torque_line(result))
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    print(f'controller work per simulated second, simultaneous scenario, median of '
          f'{args.runs} interleaved runs')
    own = {c: [] for c in ('rmrctc', 'mrctc', 'ctc')}
    evals = {}
    for c in own:
        simulate(setup, c, duration=0.1, compiled=False)
    for _ in range(args.runs):
        for c in own:
            r = simulate(setup, c, compiled=False)
            own[c].append(r.meta['controller_seconds_per_sim_second'])
            evals[c] = r.meta['dynamics_evaluations_per_sim_second']
    base = statistics.median(own['rmrctc'])
    for c, values in own.items():
        m = statistics.median(values)
        print(f'  {c:7s} {m * 1e3:7.2f} ms per simulated s ({m / base:4.2f}x RMRCTC), '
              f'{evals[c]:5.0f} Newton-Euler evaluations per simulated s')


if __name__ == '__main__':
    main()
