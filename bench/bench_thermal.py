"""The I^2 t guard's default rating against the protocols: the largest load (1: the rating,
thermal_warn_at: the warning) that each controller's applied torque reaches on each joint,
over both scenarios, for the realistic and the ideal condition sets, offline. A load above
thermal_warn_at would warn in a normal run; above 1 it would derate, and the graph would no
longer equal the offline simulator. Also the guard's cost per 1 ms step.
Usage: python bench/bench_thermal.py"""
import time

import numpy as np

from exo_rmrctc.config import offline_files
from exo_rmrctc.core.control.laws import LAWS
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.safety.thermal import ThermalGuard
from exo_rmrctc.core.simulator import simulate


def largest_load(p, tau, dt):
    """(n,) the largest load over the run of a guard with the section's rating."""
    guard = ThermalGuard(p['continuous_torque'], p['effort_limit'],
                         p['thermal_time_constant_s'], p['thermal_warn_at'],
                         np.asarray(p['effort_limit'], dtype=float).copy())
    worst = np.zeros(tau.shape[1])
    for row in tau:
        guard.heat(row, dt)
        np.maximum(worst, guard.load, out=worst)
    return worst


def main():
    overall = 0.0
    for conditions in ('realistic', 'ideal'):
        for scenario in ('sequential', 'simultaneous'):
            config = load_config(offline_files(conditions), {'/**': {'scenario': scenario}})
            p = config['plant_simulator']
            dt = config['/**']['base_period_s']
            for name in LAWS:
                result = simulate(build_setup(config), controller=name)
                load = largest_load(p, result.tau_applied[:-1], dt)
                overall = max(overall, load.max())
                print(f'{conditions:9s} {scenario:12s} {name:16s} largest load '
                      f'{load.max():.3f} (joint {int(load.argmax())}), per joint '
                      f'{", ".join(f"{x:.3f}" for x in load)}')
    print(f'largest load of all: {overall:.3f} (warning at '
          f'{p["thermal_warn_at"]:g}, derate at 1)')
    guard = ThermalGuard(p['continuous_torque'], p['effort_limit'], 60.0, 0.8,
                         np.asarray(p['effort_limit'], dtype=float).copy())
    tau = np.ones(7)
    guard.heat(tau, dt)
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(20000):
            guard.heat(tau, dt)
        runs.append((time.perf_counter() - start) / 20000 * 1e6)
    print(f'heat(): {np.median(runs):.2f} us per step (median of 5)')


if __name__ == '__main__':
    main()
