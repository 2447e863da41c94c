"""Fault injection on the real node graph (issue 5, docs/safety.md): the e-stop and a killed
recorder. Every test runs in its own domain and the launcher (or the processes fixture) stops
every process it started. The garbage flood and the killed controller are not yet reliable
on this 2-core host and run as bench/bench_faults.py (docs/safety.md says why)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import node_command
from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.cli import _packaged_config
from exo_rmrctc.core.params import load_config
from exo_rmrctc.analysis.metrics import safe_torque_rows
from exo_rmrctc.graph.launcher import run_graph
from exo_rmrctc.io.bag import read_messages
from exo_rmrctc.io.bag import read_run

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]


def _realtime():
    return load_config(_packaged_config('realtime.yaml'),
                       overrides={'/**': {'scenario': 'sequential'}})


@pytest.mark.parametrize('lockstep', [True, False])
def test_estop_engages_at_once_latches_and_resets(tmp_path, ros_env, lockstep):
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from exo_rmrctc.nodes.common import ESTOP_QOS
    if lockstep:
        config = load_config(overrides={'/**': {'scenario': 'sequential', 'lockstep': True},
                                        'plant_simulator': {'duration_s': 6.0}})
    else:
        config = _realtime()
    events, state = {}, {}

    def during(graph, node, elapsed):
        if 'pub' not in state:
            state['pub'] = node.create_publisher(Bool, '/exo/estop', ESTOP_QOS)
            state['reset'] = [node.create_client(Trigger, f'/{n}/reset_estop')
                              for n in ('plant_simulator', 'joint_controller')]
        if elapsed >= 1.0 and 'on' not in events:
            events['on'] = time.time_ns()
            state['pub'].publish(Bool(data=True))
        elif elapsed >= 1.5 and 'off' not in events:
            state['pub'].publish(Bool(data=False))      # released, but still latched ...
            events['off'] = time.time_ns()
        elif elapsed >= 2.5 and 'reset' not in events:
            events['reset'] = time.time_ns()            # ... until the reset
            state['futures'] = [c.call_async(Trigger.Request()) for c in state['reset']]

    bag, _memory, codes = run_graph(config, tmp_path, tmp_path / 'run.mcap', 6.0,
                                    lockstep=lockstep, domain_id=int(ros_env['ROS_DOMAIN_ID']),
                                    during=during, progress=lambda *_: None)
    assert all(code == 0 for code in codes.values()), codes
    assert all(f.done() and f.result().success for f in state['futures'])
    assert len(list(read_messages(bag, ['/exo/estop']))) == 2      # the e-stop is in the bag
    diag = last_diagnostics(bag)
    assert diag['plant_simulator']['estop_engagements'] == '1'
    if lockstep:
        # (in real time the recorder may lose the last diagnostics: the torque shows it below)
        assert diag['plant_simulator']['estop_engaged'] == 'False'
        assert diag['joint_controller']['estop_engaged'] == 'False'
    result = read_run(bag)
    damping = np.asarray(config['plant_simulator']['safe_damping'])
    limit = np.asarray(config['plant_simulator']['effort_limit'])
    safe = safe_torque_rows(result, damping, limit)
    if lockstep:
        # rows are steps: the plant received it at step s and applied the safe torque from
        # that step on (within one 1 kHz cycle), until the reset
        received = int(diag['plant_simulator']['estop_step'])
        first = int(np.flatnonzero(safe[received:])[0]) + received
        assert first - received <= 1, (first, received)
        assert safe[first:first + 200].all()
        assert not safe[-200:].any()                 # control again after the reset
    else:
        t_abs = result.t[:-1] + result.meta['t0_ns'] * 1e-9
        on, reset = events['on'] * 1e-9, events['reset'] * 1e-9
        first = int(np.flatnonzero(safe & (t_abs >= on))[0])
        delay = t_abs[first] - on
        # publish (from the normal-priority launcher, itself starved next to the SCHED_FIFO
        # graph) to applied torque; measured 2-35 ms on a quiet host, 182 ms in a loaded CI run
        assert delay < 0.5, delay
        print(f'e-stop: engaged {delay * 1e3:.1f} ms after it was published')
        latched = (t_abs > t_abs[first]) & (t_abs < reset)
        assert safe[latched].mean() > 0.95     # through the release, until the reset
        assert not safe[t_abs > reset + 0.5].any()


def test_bag_survives_sigkill_of_the_recorder(tmp_path, ros_env, processes):
    from mcap.reader import make_reader
    bag = tmp_path / 'rec.mcap'
    params = tmp_path / 'params.yaml'
    params.write_text(load_config(overrides={'plant_simulator': {'start_paused': True}})
                      .to_yaml())
    rec = processes(node_command('recorder', '-p', f'path:={bag}', '-p', 'chunk_size_kib:=64'),
                    ros_env, tmp_path / 'recorder.log')
    processes(node_command('plant_simulator', '--params-file', str(params)), ros_env,
              tmp_path / 'plant.log')
    time.sleep(8.0)                       # both up; the plant publishes its paused state
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(10)
    with open(bag, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:         # noqa: BLE001 - the torn end
            summary = None
    assert summary is None                                # not finalised ...
    messages = list(read_messages(bag, ['/joint_states']))
    assert len(messages) > 500                            # ... yet it reads back
    recovered = tmp_path / 'recovered.mcap'
    done = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'recover', str(bag),
                           str(recovered)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with open(recovered, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count >= len(messages)
