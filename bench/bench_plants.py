"""The plant engines side by side (core/plants/): microseconds per 1 ms step, and the offline
run of each.

Each engine steps the realistic plant (config/realistic.yaml) from the trajectory's first
pose with the torque of a tracking run replayed (the offline simulator's commands, so each
engine integrates what it would meet), interleaved run by run so that a slow spell of the
host hits both; medians of --runs runs. Then the whole offline run of each engine
(`simulate --plant-engine`), stepped from Python for both (the built-in plant's compiled
loop is faster still: bench/bench_simulate.py). Usage: python bench/bench_plants.py [--runs 7]
"""
import argparse
import statistics
import time

from exo_rmrctc.config import offline_files
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.plants.engines import ENGINES
from exo_rmrctc.core.plants.engines import make_plant
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate


def _setup(engine):
    return build_setup(load_config(offline_files('realistic'),
                                   {'plant_simulator': {'engine': engine}}))


def step_us(setup, commands):
    """us per step of a fresh plant of the setup's engine over the commands."""
    plant = make_plant(setup.config['plant_simulator']['engine'], setup.plant_model,
                       setup.plant_friction, setup.rates.base_period,
                       setup.config['plant_simulator'])
    q0, qd0, _ = setup.trajectory.sample_at(0.0)
    plant.reset(q0, qd0)
    plant.warm_up()
    start = time.perf_counter()
    for tau in commands:
        plant.step(tau)
    return (time.perf_counter() - start) / len(commands) * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--runs', type=int, default=7)
    args = parser.parse_args()
    setups = {engine: _setup(engine) for engine in ENGINES}
    commands = simulate(setups['builtin']).tau_cmd
    steps = {engine: [] for engine in ENGINES}
    runs = {engine: [] for engine in ENGINES}
    for _ in range(args.runs):
        for engine, setup in setups.items():
            steps[engine].append(step_us(setup, commands))
            start = time.perf_counter()
            result = simulate(setup, compiled=False)
            runs[engine].append((time.perf_counter() - start) / result.duration)
    print(f'plant engines, realistic set, {len(commands)} steps of 1 ms, medians of '
          f'{args.runs} interleaved runs')
    print(f'{"engine":10s} {"us per step":>12s} {"offline run, wall s per sim s":>31s}')
    for engine in ENGINES:
        print(f'{engine:10s} {statistics.median(steps[engine]):12.1f} '
              f'{statistics.median(runs[engine]):31.4f}')
    ratio = statistics.median(m / b for m, b in zip(steps['mujoco'], steps['builtin']))
    print(f"mujoco / builtin per step: {ratio:.2f} (median of the runs' ratios)")


if __name__ == '__main__':
    main()
