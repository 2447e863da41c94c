"""Tracking through a controller_manager's stand-ins against the same run without them: the
graph of test/processes/test_ros2_control_graph.py (the joint controller's commands reach the
simulated leg only through a JointGroupEffortController and topic-based hardware, its states
come back through joint_state_broadcaster) and `exo-rmrctc run --conditions ideal` (the same
real-time parameters, config/realtime.yaml, its plant taking the commands directly), each the
whole sequential scenario, recorded; then the direct run again with --delay-periods the
periods the stand-ins add between a state and the command computed from it (the plant's
state_to_command_p50_ms on either path). Per run it prints the plant's state-to-command time
(p50, p99) and the states the joint controller refused (its diagnostics' *_rejected: too
old on a stalled host, malformed, ...) on each path, each joint's max |error| (deg) through
the stand-ins (on /joint_states, which joint_state_broadcaster stamps with its update time,
and on the leg's own states at their measurement stamps), without them, and without them at
the same delay, and the ratios; then the medians.
Usage: python bench/bench_stand_ins_tracking.py [--runs 3]
"""
import argparse
import json
import math
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'test' / 'processes'), str(ROOT / 'test')]

from graph_session import graph_session  # noqa: E402


def _loop(diagnostics):
    """(the plant's state-to-command p50 and p99, ms; {reject key: count} of every node) from
    {node: {key: value}}."""
    plant = diagnostics['plant_simulator']
    rejects = {f'{node} {k}': int(v) for node, values in diagnostics.items()
               for k, v in values.items() if '_rejected_' in k and int(v)}
    return (float(plant['state_to_command_p50_ms']), float(plant['state_to_command_p99_ms']),
            rejects)


def _through_stand_ins(tmp, domain, duration):
    """(max |error| per joint, deg, on /joint_states; the same on the leg's own states;
    _loop) of the graph behind the stand-ins."""
    from conftest import node_command
    import rclpy
    from sensor_msgs.msg import JointState
    from test_ros2_control_graph import PLANT_STATES
    from test_ros2_control_graph import start_graph

    from exo_rmrctc.analysis.report import last_diagnostics
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.run_reader import read_run
    bag = tmp / 'stand_ins.mcap'
    with graph_session(domain, 'bench_stand_ins_tracking') as (env, spawn, node):
        recorder = spawn(node_command('recorder', '-p', f'path:={bag}'), env,
                         tmp / 'recorder.log')
        # the leg's own states, stamped at their measurement
        measured = []
        node.create_subscription(JointState, PLANT_STATES, lambda data: measured.append(
            cdr.decode_joint_state(data)[:3]), 1000, raw=True)
        time.sleep(3.0)                     # the recorder subscribed before the graph starts
        start_graph(tmp, env, spawn, node)
        until = time.monotonic() + duration + 1.0
        while time.monotonic() < until:
            rclpy.spin_once(node, timeout_sec=0.05)
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(30)
    result = read_run(bag)
    error = np.degrees(np.abs(result.error))
    # the same reference at the leg's own stamps: joint_state_broadcaster stamps its states
    # with the update time, up to a period after their measurement
    t_ref = result.t + result.meta['t0_ns'] * 1e-9
    has = np.isfinite(result.q_ref).all(axis=1)
    stamps = np.array([m[0] * 1e-9 for m in measured])
    order = [list(measured[0][1]).index(name) for name in result.joint_names]
    q = np.array([np.asarray(m[2])[order] for m in measured])
    inside = (stamps >= t_ref[has][0]) & (stamps <= t_ref[has][-1])
    true = {name: float(np.degrees(np.abs(q[inside, j] - np.interp(
        stamps[inside], t_ref[has], result.q_ref[has, j]))).max())
        for j, name in enumerate(result.joint_names)}
    return ({name: float(np.nanmax(error[:, j])) for j, name in enumerate(result.joint_names)},
            true, _loop(last_diagnostics(bag)))


def _without(tmp, domain, delay_periods=0):
    """(max |error| per joint, deg; _loop) of `exo-rmrctc run` on the same parameters."""
    bag = tmp / f'direct_{domain}.mcap'
    subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--conditions', 'ideal',
                    '--scenario', 'sequential', '--bag', str(bag), '--no-figures',
                    '--delay-periods', str(delay_periods), '--domain-id', str(domain)],
                   check=True, capture_output=True, timeout=600)
    out = bag.with_suffix('')
    summary = json.loads((out / 'summary.json').read_text())
    diagnostics = json.loads((out / 'diagnostics.json').read_text())
    return ({name: row['max_abs_error_deg'] for name, row in summary['joints'].items()},
            _loop(diagnostics))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=3, help='runs of each path (default 3)')
    args = parser.parse_args()
    from test_ros2_control_graph import config

    from exo_rmrctc.core.run_setup import build_setup
    duration = build_setup(config()).trajectory.duration
    period = config()['/**']['base_period_s']
    domain = 100 + os.getpid() % 100
    rows = {}
    for run in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = pathlib.Path(tmp)
            stand_ins, true, loop_in = _through_stand_ins(tmp, domain + 3 * run, duration)
            direct, loop_out = _without(tmp, domain + 3 * run + 1)
            # a command acts from the plant's first cycle after it arrived
            added = max(0, math.ceil(loop_in[0] * 1e-3 / period)
                        - math.ceil(loop_out[0] * 1e-3 / period))
            delayed, _loop_delayed = _without(tmp, domain + 3 * run + 2, added)
        for label, (p50, p99, rejects) in (('through', loop_in), ('without', loop_out)):
            print(f'run {run + 1} {label}: state to command p50 {p50:.2f} ms, p99 {p99:.2f} '
                  f'ms; refused: {rejects or "none"}')
        print(f'  the stand-ins add {added} periods')
        for name in direct:
            row = (stand_ins[name], true[name], direct[name], delayed[name])
            rows.setdefault(name, []).append(row)
            print(f"  {name:18s} {row[0]:.4f} deg through ({row[1]:.4f} on the leg's own "
                  f'stamps), {row[2]:.4f} without (x{row[0] / row[2]:.2f}), {row[3]:.4f} '
                  f'without at +{added} periods')
    print('medians:')
    for name, found in rows.items():
        through, own, direct, delayed = (statistics.median(r[i] for r in found)
                                         for i in range(4))
        print(f'  {name:18s} {through:.4f} deg through (x{through / direct:.2f}, '
              f"+{through - direct:.4f}), {own:.4f} on the leg's stamps (x{own / direct:.2f},"
              f' +{own - direct:.4f}), {direct:.4f} without, {delayed:.4f} without at the '
              'same delay')

if __name__ == '__main__':
    main()
