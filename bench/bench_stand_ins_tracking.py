"""Tracking through a controller_manager's stand-ins against the same run without them: the
graph of test/processes/test_ros2_control_graph.py (the joint controller's commands reach the
simulated leg only through a JointGroupEffortController and topic-based hardware, its states
come back through joint_state_broadcaster) and `exo-rmrctc run --conditions ideal` (the same
real-time parameters, config/realtime.yaml, its plant taking the commands directly), each the
whole sequential scenario, recorded. Per run it prints each joint's max |error| (deg) on
either path, their ratio, and the contract rejects every node counted (its diagnostics'
*_rejected), then the medians.
Usage: python bench/bench_stand_ins_tracking.py [--runs 3]
"""
import argparse
import json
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


def _rejects(diagnostics):
    """The contract rejects in {node: {key: value}}: every node's *_rejected totals."""
    return sum(int(v) for values in diagnostics.values() for k, v in values.items()
               if k.endswith('_rejected'))


def _through_stand_ins(tmp, domain, duration):
    """(max |error| per joint, deg; rejects) of the graph behind the stand-ins."""
    from conftest import node_command
    import rclpy
    from test_ros2_control_graph import start_graph

    from exo_rmrctc.analysis.report import last_diagnostics
    from exo_rmrctc.io.run_reader import read_run
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    started = []

    def spawn(args, env, log):
        p = subprocess.Popen(args, stdout=open(log, 'w'), stderr=subprocess.STDOUT, env=env,
                             start_new_session=True)
        started.append(p)
        return p
    bag = tmp / 'stand_ins.mcap'
    rclpy.init()
    node = rclpy.create_node('bench_stand_ins_tracking')
    try:
        recorder = spawn(node_command('recorder', '-p', f'path:={bag}'), env,
                         tmp / 'recorder.log')
        time.sleep(3.0)                     # the recorder subscribed before the graph starts
        start_graph(tmp, env, spawn, node)
        time.sleep(duration + 1.0)
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(30)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in started:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    result = read_run(bag)
    error = np.degrees(np.abs(result.error))
    return ({name: float(np.nanmax(error[:, j])) for j, name in enumerate(result.joint_names)},
            _rejects(last_diagnostics(bag)))


def _without(tmp, domain):
    """(max |error| per joint, deg; rejects) of `exo-rmrctc run` on the same parameters."""
    bag = tmp / 'direct.mcap'
    subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--conditions', 'ideal',
                    '--scenario', 'sequential', '--bag', str(bag), '--no-figures',
                    '--domain-id', str(domain)], check=True, capture_output=True, timeout=600)
    out = bag.with_suffix('')
    summary = json.loads((out / 'summary.json').read_text())
    diagnostics = json.loads((out / 'diagnostics.json').read_text())
    return ({name: row['max_abs_error_deg'] for name, row in summary['joints'].items()},
            _rejects(diagnostics))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=3, help='runs of each path (default 3)')
    args = parser.parse_args()
    from test_ros2_control_graph import config

    from exo_rmrctc.core.run_setup import build_setup
    duration = build_setup(config()).trajectory.duration
    domain = 100 + os.getpid() % 100
    ratios = {}
    for run in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            stand_ins, rejects_in = _through_stand_ins(pathlib.Path(tmp), domain + 2 * run,
                                                       duration)
            direct, rejects_out = _without(pathlib.Path(tmp), domain + 2 * run + 1)
        print(f'run {run + 1}: rejects {rejects_in} through the stand-ins, {rejects_out} '
              'without')
        for name in direct:
            ratio = stand_ins[name] / direct[name]
            ratios.setdefault(name, []).append((stand_ins[name], direct[name], ratio))
            print(f'  {name:18s} {stand_ins[name]:.4f} deg through, {direct[name]:.4f} '
                  f'without: x{ratio:.2f}')
    print('medians:')
    for name, rows in ratios.items():
        through, direct, ratio = (statistics.median(r[i] for r in rows) for i in range(3))
        print(f'  {name:18s} {through:.4f} deg through, {direct:.4f} without: x{ratio:.2f} '
              f'(+{through - direct:.4f} deg)')


if __name__ == '__main__':
    main()
