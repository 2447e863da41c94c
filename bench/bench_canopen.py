"""The CANopen driver's cost: its cyclic master (canopen/master.py, the driver node's work
less ROS) against the drive emulator in another process, over python-can's udp_multicast,
at several rates, beside the built-in plant's step at the same rates and the bus load each
rate would put on the configured buses. Prints figures; asserts nothing.

    python bench/bench_canopen.py [--duration 10] [--rates 250,500,1000]
"""
import argparse
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _files(folder, rate):
    from exo_rmrctc.core.params import load_config
    graph = load_config([ROOT / 'config' / 'realistic.yaml'],
                        {'/**': {'base_period_s': 1.0 / rate, 'model_rate_ratio': 1}})
    params = folder / f'params_{rate}.yaml'
    params.write_text(graph.to_yaml())
    doc = yaml.safe_load((ROOT / 'config' / 'canopen.yaml').read_text())
    body = doc['canopen_driver']['ros__parameters']
    body['max_bus_load'] = 0.95          # measure the CPU even where a real bus would not fit
    for i, bus in enumerate(body['buses']):
        body[bus]['port'] = 45500 + 10 * (rate // 50) + i
    for joint in graph['/**']['joints']:
        body[joint]['eds'] = str(ROOT / 'config' / 'exo_drive.eds')
    canopen = folder / f'canopen_{rate}.yaml'
    canopen.write_text(yaml.safe_dump(doc))
    return graph, params, canopen


def master_run(rate, duration, folder):
    from exo_rmrctc.canopen import cia402
    from exo_rmrctc.canopen import config as canopen_config
    from exo_rmrctc.canopen.master import Master
    graph, params, canopen = _files(folder, rate)
    p = graph['plant_simulator']
    emulator = subprocess.Popen(
        [sys.executable, '-m', 'exo_rmrctc.nodes.drive_emulator', '--canopen', str(canopen),
         '--graph-config', str(params)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    try:
        line = emulator.stdout.readline()
        while line and 'waiting for the driver' not in line:
            line = emulator.stdout.readline()
        config = canopen_config.load(canopen, graph['/**']['joints'], rate)
        master = Master(config, rate)
        master.start(p['effort_limit'])
        tau = np.zeros(len(config.joints))
        t0, cpu0, k = time.monotonic(), time.process_time(), 0
        while time.monotonic() - t0 < duration:
            master.exchange(tau, cia402.Target.ENABLED)
            master.health(time.monotonic())
            q, qd, _ = master.readings()
            tau = -np.asarray(p['safe_damping']) * qd       # a torque that depends on the state
            k += 1
            time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
        cpu = (time.process_time() - cpu0) / (time.monotonic() - t0)
        incomplete = master.incomplete / max(master.cycles, 1)
        achieved = master.cycles / (time.monotonic() - t0)
        loads = config.loads(rate)
        master.close()
    finally:
        emulator.terminate()
        out, _ = emulator.communicate(timeout=20)
    last = [ln for ln in out.splitlines() if 'CPU' in ln]
    emulator_cpu = float(last[-1].split('CPU ')[1].split(' %')[0]) / 100 if last else float('nan')
    return achieved, cpu, emulator_cpu, incomplete, loads


def plant_cpu(rate, duration):
    """The built-in plant's step at rate, with the same sleep-paced loop (one process)."""
    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.core.plants.engines import make_plant
    from exo_rmrctc.core.run_setup import build_setup
    graph = load_config([ROOT / 'config' / 'realistic.yaml'],
                        {'/**': {'base_period_s': 1.0 / rate, 'model_rate_ratio': 1}})
    p, setup = graph['plant_simulator'], build_setup(graph)
    plant = make_plant('builtin', setup.plant_model, setup.plant_friction, 1.0 / rate, p)
    q0, qd0, _ = setup.trajectory.sample_at(0.0)
    plant.reset(q0, qd0)
    plant.warm_up()
    t0, cpu0, k = time.monotonic(), time.process_time(), 0
    while time.monotonic() - t0 < duration:
        plant.step(-np.asarray(p['safe_damping']) * plant.qd)
        k += 1
        time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
    return (time.process_time() - cpu0) / (time.monotonic() - t0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--rates', default='250,500,1000')
    args = parser.parse_args(argv)
    rates = [int(r) for r in args.rates.split(',')]
    print('rate Hz | achieved Hz | master CPU | emulator CPU | cycles missing TPDOs | '
          'built-in plant CPU | worst bus load (config/canopen.yaml, 1 Mbit/s)')
    with tempfile.TemporaryDirectory() as folder:
        for rate in rates:
            try:
                achieved, cpu, emu, incomplete, loads = master_run(rate, args.duration,
                                                                   pathlib.Path(folder))
            except ValueError as exc:        # the driver refuses the rate: so does the bench
                print(f'{rate} | refused: {exc}', flush=True)
                continue
            plant = plant_cpu(rate, args.duration)
            worst = max(loads.values(), key=lambda load: load.load)
            print(f'{rate} | {achieved:.0f} | {100 * cpu:.1f} % | {100 * emu:.1f} % | '
                  f'{100 * incomplete:.1f} % | {100 * plant:.1f} % | {100 * worst.load:.0f} % '
                  f'({worst.name})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
