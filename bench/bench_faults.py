"""Fault injection that is not yet reliable enough for the test suite on this 2-core host
(docs/safety.md): garbage on every input at kHz rates, and kill -9 of the joint controller
with a restart. Each scenario runs the real graph, checks what it should and prints the
figures; the exit code is the number of scenarios that failed a check.
Usage: python bench/bench_faults.py [--runs N]
"""
import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import traceback

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test/graph'))

from exo_rmrctc.analysis.report import last_diagnostics  # noqa: E402
from exo_rmrctc.cli import _packaged_config  # noqa: E402
from exo_rmrctc.core.params import load_config  # noqa: E402
from exo_rmrctc.analysis.metrics import safe_torque_rows  # noqa: E402
from exo_rmrctc.graph.launcher import run_graph  # noqa: E402
from exo_rmrctc.io.bag import read_run  # noqa: E402


def _realtime():
    return load_config(_packaged_config('realtime.yaml'),
                       overrides={'/**': {'scenario': 'sequential'}})


def _moving(result):
    return result.t >= result.t[np.abs(result.qd).max(axis=1) > 0][0]


def garbage(tmp_path, ros_env):
    counts = tmp_path / 'sent.json'
    flood = subprocess.Popen([sys.executable, str(ROOT / 'test/graph/flood.py'), '--seconds',
                              '3', '--rate', '4000', '--wait', '3', '--out', str(counts)],
                             env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                             start_new_session=True)
    try:
        config = _realtime()
        bag, _memory, codes = run_graph(config, tmp_path, tmp_path / 'run.mcap', 10.0,
                                        domain_id=int(ros_env['ROS_DOMAIN_ID']),
                                        progress=lambda *_: None)
        assert flood.wait(30) == 0
    finally:
        if flood.poll() is None:
            os.killpg(flood.pid, signal.SIGKILL)
            flood.wait(5)
    assert all(code == 0 for code in codes.values()), codes     # nothing crashed
    report = json.loads(counts.read_text())
    # 4 kHz asked for; what a normal-priority process gets through next to the SCHED_FIFO
    # graph on two cores is less (measured in docs/safety.md)
    assert report['messages'] >= 300
    print(f"garbage: {report['messages']} messages in {report['seconds']:.2f} s")
    diag = last_diagnostics(bag)
    where = {'/effort_controller/commands': ('plant_simulator', 'commands'),
             '/joint_states': ('joint_controller', 'joint_states'),
             '/exo/model_state': ('joint_controller', 'model_state'),
             '/exo/reference': ('model_node', 'reference')}
    for topic, sent in report['sent'].items():
        node, prefix = where[topic]
        for reason, n in sent.items():
            got = int(diag[node].get(f'{prefix}_rejected_{reason}', 0))
            assert got == n, (topic, reason, got, n)
    # control continued: the flood's bursts can delay the controller's valid states past
    # max_state_age_s, so it may pass through its safe torque and ramp back (measured: 1-3
    # times, 2.6-11 deg while it lasts); nothing saturates and it tracks again after it
    result = read_run(bag)
    error = np.degrees(np.abs(result.error)).max(axis=1)
    print(f'garbage: worst error {np.nanmax(error[_moving(result)]):.2f} deg')
    limit = np.asarray(config['plant_simulator']['effort_limit'])
    assert np.nanmax(np.abs(result.tau_applied) / limit) < 0.95
    assert error[result.t > result.t[-1] - 1.0].max() < 1.0
    assert result.meta['dropped_messages'] >= sum(report['sent']['/joint_states'].values())


def killed_controller(tmp_path, ros_env):
    config = _realtime()
    timeout = config['plant_simulator']['command_timeout_s']
    events = {}

    def during(graph, _node, elapsed):
        if elapsed >= 2.0 and 'kill' not in events:
            graph.kill('joint_controller')
            events['kill'] = time.time_ns()
        elif elapsed >= 4.0 and 'restart' not in events:
            graph.start(['joint_controller'], priority=50)
            events['restart'] = time.time_ns()

    bag, _memory, codes = run_graph(config, tmp_path, tmp_path / 'run.mcap', 14.0,
                                    domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                                    progress=lambda *_: None)
    assert all(code == 0 for code in codes.values()), codes
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    kill, restart = events['kill'] * 1e-9, events['restart'] * 1e-9
    damping = np.asarray(config['plant_simulator']['safe_damping'])
    limit = np.asarray(config['plant_simulator']['effort_limit'])
    safe = safe_torque_rows(result, damping, limit)
    ts = t_abs[:-1]
    after = np.flatnonzero((ts > kill) & safe)
    assert after.size, 'the plant never applied the safe torque'
    engaged = ts[after[0]] - kill
    print(f'killed controller: safe torque {engaged * 1e3:.0f} ms after the kill')
    # within the command timeout of the last command (measured: 0.05-0.06 s after the kill)
    assert engaged <= timeout + 0.03, engaged
    # ... and held until the restarted controller's commands arrive
    first_command = ts[(ts > restart) & ~safe][0]
    held = (ts > ts[after[0]]) & (ts < first_command)
    assert safe[held].all(), safe[held].mean()
    print(f'killed controller: restarted process commanding {first_command - restart:.2f} s '
          'after its start')
    # the leg comes to rest under the damping (measured: below 0.1 rad/s after 2 s)
    last = (t_abs > restart - 0.3) & (t_abs < restart)
    first = (t_abs > kill) & (t_abs < kill + 0.3)
    assert np.abs(result.qd[last]).max() < max(0.3, 0.5 * np.abs(result.qd[first]).max())
    # the restart ramps in: no torque step (measured: at most 1.5 N m per ms, as in normal
    # tracking), and tracking resumes
    step = np.abs(np.diff(result.tau_applied, axis=0)).max(axis=1)
    normal = step[(t_abs[1:] > kill - 1.5) & (t_abs[1:] < kill)].max()
    resumed = step[(t_abs[1:] > restart) & (t_abs[1:] < first_command + 2.0)].max()
    print(f'killed controller: largest torque step per period {resumed:.2f} N m after the '
          f'restart, {normal:.2f} N m in normal tracking')
    assert resumed < max(5.0, 2 * normal), (resumed, normal)
    error = np.degrees(np.abs(result.error)).max(axis=1)
    assert error[t_abs > t_abs[-1] - 0.5].max() < 2.0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--runs', type=int, default=1)
    args = ap.parse_args()
    failed = 0
    for k in range(args.runs):
        for scenario in (garbage, killed_controller):
            env = dict(os.environ, ROS_DOMAIN_ID=str(150 + (os.getpid() + k) % 50),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            os.environ.update(env)
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    scenario(pathlib.Path(tmp), env)
                    print(f'{scenario.__name__} run {k + 1}: ok')
                except AssertionError:
                    failed += 1
                    print(f'{scenario.__name__} run {k + 1}: FAILED '
                          + traceback.format_exc().strip().splitlines()[-1])
    return failed


if __name__ == '__main__':
    raise SystemExit(main())
