"""The node graph's timing and memory (issue 4, section 8).

Real time, all nodes plus the recorder, simultaneous scenario repeated for --duration s:
plant loop rate, period p50/p99/max, cycles on time (started within half a period of their
deadline), state-to-command latency (plant's state stamp to the command's arrival), RSS of
every node process at the end. --long S adds a run of S s for the recorder's memory over
time (600 for the issue's 10 minutes). Then lockstep: simulated seconds per wall second on
the sequential scenario.
Usage: python bench/bench_graph.py [--duration 60] [--long 600] [--no-lockstep]
"""
import argparse
import os
import pathlib
import tempfile
import time

import numpy as np

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.cli import _packaged_config
from exo_rmrctc.core.params import load_config
from exo_rmrctc.graph.launcher import run_graph
from exo_rmrctc.io.bag import read_messages
from exo_rmrctc.io.bag import read_run

RATES = {'/joint_states': 1000, '/effort_controller/commands': 1000, '/exo/reference': 100,
         '/exo/model_state': 100}
KEYS = ('rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms', 'on_time_fraction',
        'overruns', 'skipped', 'state_to_command_p50_ms', 'state_to_command_p99_ms',
        'command_timeouts', 'scheduling', 'loop_scheduling', 'input_scheduling')


def realtime(duration, out, domain):
    cycles = int(duration // 8) + 2     # two 4 s cycles per 8 s, enough to cover the run
    config = load_config(_packaged_config('realtime.yaml'),
                         overrides={'/**': {'scenario': 'simultaneous', 'cycles': cycles}})
    bag, memory, codes = run_graph(config, out, pathlib.Path(out) / 'run.mcap', duration,
                                   domain_id=domain, progress=lambda *_: None)
    result = read_run(bag)
    limit = np.array(config['plant_simulator']['effort_limit'])
    saturated = np.nanmax(np.abs(result.tau_applied) / limit, axis=1) >= 0.95
    worst = np.degrees(np.nanmax(np.abs(result.error), axis=0))
    print(f'  tracking: max |error| per joint {np.round(worst, 2).tolist()} deg; '
          f'{saturated.mean() * 100:.1f} % of samples with an actuator at its limit '
          f'({"UNSTABLE episode" if saturated.any() else "stable"})')
    print('  recorded: ' + ', '.join(f'{t} {100 * share:.1f} %'
                                     for t, share in recorded_share(bag).items()))
    return last_diagnostics(bag), memory, codes, bag.stat().st_size


def recorded_share(bag):
    """Messages in the bag per topic over what its rate gives for the span it covers."""
    stamps = {t: [] for t in RATES}
    for topic, _type, log_ns, *_ in read_messages(bag, topics=list(RATES)):
        stamps[topic].append(log_ns)
    return {t: len(s) / (1 + RATES[t] * (max(s) - min(s)) * 1e-9) if s else 0.0
            for t, s in stamps.items()}


def report(duration, diag, memory, codes, size):
    plant = diag.get('plant_simulator', {})
    print(f'real time, {duration:g} s, all nodes + recorder (exit codes {codes})')
    for key in KEYS:
        if key in plant:
            print(f'  plant {key}: {plant[key]}')
    ctrl = diag.get('joint_controller', {})
    print(f'  joint_controller: {ctrl.get("scheduling")}, state period p99 '
          f'{ctrl.get("state_period_p99_ms")} ms, max {ctrl.get("state_period_max_ms")} ms, '
          f'safe-mode entries {ctrl.get("safe_mode_entries")}, stale states dropped '
          f'{ctrl.get("joint_states_rejected_stamp_too_old", 0)}')
    print('  RSS at the end (MiB): ' + ', '.join(f'{k} {v:.0f}' for k, v in memory.items()
                                               if v is not None))
    print(f'  bag: {size / 2**20:.1f} MiB')


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--long', type=float, default=0.0)
    parser.add_argument('--no-lockstep', action='store_true')
    args = parser.parse_args()
    domain = 1 + os.getpid() % 100
    with tempfile.TemporaryDirectory() as tmp:
        report(args.duration, *realtime(args.duration, f'{tmp}/rt', domain))
        if args.long:
            report(args.long, *realtime(args.long, f'{tmp}/long', domain))
        if args.no_lockstep:
            return
        config = load_config(overrides={'/**': {'scenario': 'sequential', 'lockstep': True},
                                        'plant_simulator': {'duration_s': 28.0}})
        messages = []
        start = time.monotonic()
        run_graph(config, f'{tmp}/ls', f'{tmp}/ls/run.mcap', 28.0, lockstep=True,
                  domain_id=domain, progress=messages.append)
        print(f'lockstep, sequential 28 s: {[m for m in messages if m.startswith("ran")][0]}; '
              f'{time.monotonic() - start:.1f} s including start-up')


if __name__ == '__main__':
    main()
