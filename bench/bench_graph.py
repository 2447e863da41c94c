"""The node graph's headroom: CPU, timing, recording, start-up, lockstep speed.

Real time, all nodes plus the recorder, --scenario (simultaneous), on the --conditions set
with its --controller (as `exo-rmrctc run` starts them: realistic, its rmrctc-observer, by
default), --runs runs of --duration s in each arrangement (--arrangements: one container
process, each node its own, or two: the recorder apart), with an outside normal-priority
subscriber counting /joint_states (--no-outside: none). Per run it prints:
- CPU of the graph's processes over the run, in cores, and as a ratio to the offline
  simulator's CPU for the same scenario and duration, measured in the same run: its
  compiled loop (the default), and its stepped loop, which runs the same loop objects as
  the nodes, from Python; and to the graph's own loops and codecs woken once per 1 ms
  period without ROS (bench_floor.py), measured after the run;
- the plant's loop rate, cycles on time (started within half a period of the deadline),
  cycles skipped, period p99 and max, state-to-command latency p50 and p99;
- each topic's coverage in the bag (the recorder's received / (received + lost)) and the
  bag's /joint_states against the plant's cycles;
- max |error| per joint against the offline simulator with the same gains, without command
  delay and with the run's own state-to-command delays (the simulator's delay_from);
- seconds from run_graph's call to the first controlled step;
- what the outside subscriber received, against the plant's rate;
- with --live, each run also with the live view (`run --live`) and one viewer subscribed to
  every channel (test/processes/viewer.py), side by side with the run without: the same figures,
  and the CPU of the live view's threads; the viewer is a thread of the bench, or with
  --viewer-cgroup DIR a process of its own in that CPU group (outside_viewer.py).
Then lockstep (sequential 28 s, complete recording): simulated s per wall s. Medians at the
end. To see a small host, run it inside a 1-CPU cgroup without real-time rights.
Usage: python bench/bench_graph.py [--duration 60] [--runs 3] [--arrangements one,each,two]
       [--scenario S] [--conditions realistic|ideal] [--controller NAME] [--no-outside]
       [--plant-engines builtin,mujoco] [--live [--viewer-cgroup DIR]]
       [--no-lockstep] [--long 600]
"""
import argparse
import collections
import itertools
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from bench_floor import loops_at_rate
import numpy as np

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.config import graph_files
from exo_rmrctc.config import load_setup
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.launcher.graph_run import COMPOSED
from exo_rmrctc.launcher.graph_run import run_graph
from exo_rmrctc.launcher.graph_run import SEPARATE
from exo_rmrctc.launcher.processes import ros_environment

ARRANGEMENTS = {'one': COMPOSED, 'each': SEPARATE,
                'two': (tuple(n for n in COMPOSED[0] if n != 'recorder'), ('recorder',))}
HERE = pathlib.Path(__file__).resolve().parent
FLOOR_S = 20.0          # s: the loops at 1 kHz without ROS, after each run
STALL_PERIODS = 3       # a period of the plant's loop longer than this many base periods
STALL_WINDOW_S = 0.5    # s after a stall in which its transient is left out of one figure


def offline(config, duration, compiled=True):
    """(CPU s, max |error| per joint deg) of the offline simulator on the same run."""
    setup = load_setup(config)
    c0 = time.process_time()
    result = simulate(setup, duration=duration, compiled=compiled)
    return time.process_time() - c0, np.degrees(np.nanmax(np.abs(result.error), axis=0))


def _files(conditions):
    return graph_files(conditions, None, lockstep=False)


def _viewer_at_start(port, held):
    """A during() that connects a viewer subscribed to everything before the plant starts."""
    sys.path.insert(0, str(HERE.parent / 'test' / 'processes'))
    from viewer import Viewer

    def during(_graph, _node, _elapsed):
        if 'viewer' not in held:
            held['viewer'] = Viewer(port)
            held['viewer'].wait_for(['/joint_states', '/tf', '/diagnostics'])
    return during


def realtime(duration, out, domain, groups, scenario, conditions, shared, plant, outside=True,
             live=None, viewer_cgroup=None):
    cycles = int(duration // 8) + 2     # two 4 s cycles per 8 s, enough to cover the run
    config = load_config(_files(conditions), overrides={'/**': dict(
        shared, scenario=scenario, cycles=cycles, duration_s=duration),
        'plant_simulator': plant})
    listen = max(1.0, duration - 2.0)
    listener = subprocess.Popen([sys.executable, str(HERE / 'outside_subscriber.py'),
                                 '--seconds', str(listen)], env=ros_environment(domain),
                                stdout=subprocess.PIPE, text=True,
                                start_new_session=True) if outside else None
    viewer = None
    if live is not None and viewer_cgroup is not None:
        viewer = subprocess.Popen([sys.executable, str(HERE / 'outside_viewer.py'),
                                   '--port', str(live), '--seconds', str(listen),
                                   '--cgroup', str(viewer_cgroup)], stdout=subprocess.PIPE,
                                  text=True, start_new_session=True)
    held = {}
    try:
        bag, info = run_graph(config, out, pathlib.Path(out) / 'run.mcap',
                              domain_id=domain, progress=lambda *_: None, groups=groups,
                              live=live, during=None if live is None or viewer is not None
                              else _viewer_at_start(live, held))
        heard = listener.communicate(timeout=60)[0].split() if listener else []
        seen = viewer.communicate(timeout=60)[0].strip() if viewer else ''
    finally:
        for process in (listener, viewer):
            if process is not None and process.poll() is None:
                process.kill()
        if 'viewer' in held:
            held['viewer'].close()
    fig = {'startup_s': info.startup_s}
    if live is not None:
        fig['live_view_cores'] = info.live_cpu_s / info.wall_s
        if viewer is not None:
            print(f'  live view: {fig["live_view_cores"]:.3f} cores; the viewer (a process '
                  f'in the CPU group {viewer_cgroup}): {seen}')
        else:
            received = sum(len(m) for m in held['viewer'].messages.values())
            fig['viewer_cores'] = held['viewer'].cpu_s / info.wall_s
            print(f'  live view: {fig["live_view_cores"]:.3f} cores; the viewer (a thread of '
                  f'this bench, within its CPU quota) received {received} messages on '
                  f'{len(held["viewer"].messages)} topics, for {fig["viewer_cores"]:.3f} '
                  f'cores')
    print('  RSS at the end (MiB): ' + ', '.join(f'{k} {v:.0f}' for k, v in info.memory.items()
                                               if v is not None)
          + f'; bag {pathlib.Path(bag).stat().st_size / 2**20:.1f} MiB')
    cpu = sum(info.cpu_s.values())
    fig['cores'] = cpu / info.wall_s
    off_cpu, off_err = offline(config, duration)
    fig['cpu_ratio_to_offline'] = cpu / off_cpu
    fig['cpu_ratio_to_stepped'] = cpu / offline(config, duration, compiled=False)[0]
    # the same loops woken once per period without ROS (bench_floor.py): what their work
    # costs at 1 kHz on this host, which is more per cycle than back to back
    fig['cpu_ratio_to_loops'] = fig['cores'] / (loops_at_rate(min(duration, FLOOR_S)) * 1e-3)
    result = read_run(bag)
    moving = result.t >= result.t[np.abs(result.qd).max(axis=1) > 0][0] + 0.5
    err = np.degrees(np.nanmax(np.abs(result.error[moving]), axis=0))
    fig['error_ratio_to_offline'] = float(np.max(err / np.maximum(off_err, 1e-3)))
    # the same against the offline run with this run's own state-to-command delays (taken
    # from the bag): what is left is the graph's doing beyond its delays
    delayed = load_config(_files(conditions), overrides={
        '/**': dict(shared, scenario=scenario, cycles=cycles),
        'simulator': {'delay_from': str(bag)}, 'plant_simulator': plant})
    delayed_err = offline(delayed, duration)[1]
    fig['error_ratio_to_delayed'] = float(np.max(err / np.maximum(delayed_err, 1e-3)))
    # ... and by how much it is over it, deg: where both are hundredths of a degree the ratio
    # is jitter over jitter (docs/graph.md)
    fig['error_over_delayed_deg'] = float(np.max(err - delayed_err))
    # ... and without the rows in the STALL_WINDOW_S after each stall of the plant's loop (a
    # period over STALL_PERIODS base periods): the offline run replays a stall as the
    # command held over it, and this tells whether what is left comes from the stalls
    period = config['/**']['base_period_s']
    stalled = np.flatnonzero(np.diff(result.t) > STALL_PERIODS * period)
    calm = moving.copy()
    for k in stalled:
        calm &= ~((result.t >= result.t[k]) & (result.t < result.t[k] + STALL_WINDOW_S))
    calm_err = np.degrees(np.nanmax(np.abs(result.error[calm]), axis=0)) if calm.any() \
        else np.full(len(err), np.nan)
    fig['stalls'] = float(stalled.size)
    fig['error_ratio_to_delayed_outside_stalls'] = float(
        np.max(calm_err / np.maximum(delayed_err, 1e-3)))
    diag = last_diagnostics(bag)
    plant = diag.get('plant_simulator', {})
    for key in ('rate_hz', 'on_time_fraction', 'skipped', 'period_p99_ms', 'period_max_ms',
                'state_to_command_p50_ms', 'state_to_command_p99_ms'):
        fig[key] = float(plant.get(key, 'nan'))
    ctrl = diag.get('joint_controller', {})
    for key in ('safe_mode_entries', 'following_error_faults', 'model_restarts'):
        fig[key] = float(ctrl.get(key, 'nan'))
    coverage = {t: c['coverage'] for t, c in result.meta['recording'].items()}
    counts = collections.Counter(t for t, *_ in read_messages(bag, ['/joint_states']))
    if outside:
        fig['outside_share'] = int(heard[1]) / (listen * fig['rate_hz']) if heard else 0.0
    print(f'  CPU {fig["cores"]:.3f} cores ({fig["cpu_ratio_to_offline"]:.1f}x the offline '
          f'simulator, {fig["cpu_ratio_to_stepped"]:.1f}x its stepped loop, '
          f'{fig["cpu_ratio_to_loops"]:.2f}x its loops at 1 kHz without ROS); start-up '
          f'{fig["startup_s"]:.1f} s; plant {fig["rate_hz"]:.1f} Hz, '
          f'{100 * fig["on_time_fraction"]:.2f} % on time, {fig["skipped"]:.0f} skipped, '
          f'p99 {fig["period_p99_ms"]} ms, max {fig["period_max_ms"]:.1f} ms; latency p50 '
          f'{fig["state_to_command_p50_ms"]} ms, p99 {fig["state_to_command_p99_ms"]} ms')
    print(f'  error per joint {np.round(err, 3).tolist()} deg (offline '
          f'{np.round(off_err, 3).tolist()}; worst ratio {fig["error_ratio_to_offline"]:.2f}; '
          f'offline with the measured delays {np.round(delayed_err, 3).tolist()}, '
          f'worst ratio {fig["error_ratio_to_delayed"]:.2f}, at most '
          f'{fig["error_over_delayed_deg"]:.3f} deg over it; outside the '
          f'{STALL_WINDOW_S:g} s after each of the {fig["stalls"]:.0f} stalls of over '
          f'{STALL_PERIODS} periods {np.round(calm_err, 3).tolist()}, worst ratio '
          f'{fig["error_ratio_to_delayed_outside_stalls"]:.2f})')
    print(f'  joint controller: {fig["safe_mode_entries"]:.0f} safe-mode entries, '
          f'{fig["following_error_faults"]:.0f} following-error faults, '
          f'{fig["model_restarts"]:.0f} model restarts')
    print(f'  bag: {counts["/joint_states"]} /joint_states; coverage {coverage}')
    if outside:
        print(f'  outside subscriber: {" ".join(heard)} '
              f'({100 * fig["outside_share"]:.1f} % of the plant rate)')
    return fig


def lockstep(out, domain, groups, conditions, shared, plant):
    config = load_config(graph_files(conditions, None, lockstep=True), overrides={'/**': dict(
        shared, scenario='sequential', lockstep=True, duration_s=28.0),
        'plant_simulator': plant})
    bag, info = run_graph(config, out, f'{out}/run.mcap', domain_id=domain,
                          progress=lambda *_: None, groups=groups)
    rows = len(read_run(bag).t)
    speed = 28.0 / info.wall_s
    print(f'  lockstep, sequential 28 s: {speed:.2f} simulated s per wall s, {rows} states '
          f'in the bag (28001 expected), start-up {info.startup_s:.1f} s')
    return speed


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--arrangements', default='one,each')
    parser.add_argument('--scenario', default='simultaneous',
                        choices=['simultaneous', 'sequential'])
    parser.add_argument('--long', type=float, default=0.0,
                        help='then one run of this many s in the first arrangement (memory '
                        'over a long recording)')
    parser.add_argument('--conditions', default='realistic', choices=['realistic', 'ideal'],
                        help="the condition set (ideal: real time on config/realtime.yaml's "
                        "Eq 54 gains, as `run --conditions ideal`)")
    parser.add_argument('--controller', help="default: the condition set's")
    parser.add_argument('--plant-engines', default='builtin',
                        help='the plant engines to run, comma-separated (core/plants/engines.py), '
                        'each in turn within every run: side by side')
    parser.add_argument('--live', action='store_true',
                        help='each run also with the live view and a viewer, side by side')
    parser.add_argument('--viewer-cgroup', type=pathlib.Path,
                        help="with --live: the viewer a process of its own, moved into this "
                        "cgroup-v1 CPU group (with the bench in a 1-CPU cgroup: "
                        "/sys/fs/cgroup/cpu, outside the graph's quota, as Foxglove on "
                        "another machine would be)")
    parser.add_argument('--no-lockstep', action='store_true')
    parser.add_argument('--no-outside', action='store_true',
                        help='no outside subscriber (a small host running the graph alone)')
    args = parser.parse_args()
    shared = {'controller': args.controller} if args.controller else {}
    domain = 1 + os.getpid() % 100
    figures = collections.defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        engines = args.plant_engines.split(',')
        views = (None, 8765 + domain) if args.live else (None,)
        for run in range(args.runs):
            for name, engine, live in itertools.product(args.arrangements.split(','), engines,
                                                        views):
                label = (name if len(engines) == 1 else f'{name} {engine}') \
                    + ('' if live is None else ' live')
                plant = {'engine': engine}
                print(f'real time, {args.scenario}, {args.duration:g} s, arrangement {name!r}, '
                      f'plant {engine}{", live view" if live else ""}, run {run + 1}',
                      flush=True)
                fig = realtime(args.duration, f'{tmp}/{name}{engine}{live}{run}', domain,
                               ARRANGEMENTS[name], args.scenario, args.conditions, shared,
                               plant, outside=not args.no_outside, live=live,
                               viewer_cgroup=args.viewer_cgroup)
                for key, value in fig.items():
                    figures[(label, key)].append(value)
                if not args.no_lockstep and live is None:
                    figures[(label, 'lockstep_speed')].append(
                        lockstep(f'{tmp}/ls{name}{engine}{run}', domain, ARRANGEMENTS[name],
                                 args.conditions, shared, plant))
        if args.long:
            name = args.arrangements.split(',')[0]
            print(f'real time, {args.scenario}, {args.long:g} s, arrangement {name!r}, long run')
            realtime(args.long, f'{tmp}/long', domain, ARRANGEMENTS[name], args.scenario,
                     args.conditions, shared, {'engine': engines[0]},
                     outside=not args.no_outside)
    print(f'medians of {args.runs} runs:')
    for (name, key), values in sorted(figures.items()):
        print(f'  {name:>4} {key}: {statistics.median(values):.4g} '
              f'(runs: {", ".join(f"{v:.4g}" for v in values)})')


if __name__ == '__main__':
    main()
