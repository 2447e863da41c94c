"""Fault injection on the real node graph (docs/safety.md): the e-stop, a killed
recorder, garbage on every input, kill -9 of the joint controller with a restart, and
stalls (SIGSTOP, SIGCONT) of the plant's process. Every
test runs in its own domain and the launcher (or the processes fixture) stops every process
it started. The figures they print are collected, over several runs, by
bench/bench_faults.py."""
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

from conftest import node_command
from conftest import wait_recorded
from flood import kinds as garbage_kinds
import numpy as np
import pytest

from exo_rmrctc.analysis.metrics import safe_torque_rows
from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.analysis.report import statuses
from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.launcher.graph_run import run_graph

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]


ROOT = pathlib.Path(__file__).resolve().parents[2]
# The largest change of the applied torque per period while a restarted controller's
# commands ramp in (docs/safety.md). Measured: 0.1-1.1 N m.
RESUME_STEP_BOUND = 5.0      # N m per period


def _realtime(duration):
    return load_config(packaged('realtime.yaml'),
                       overrides={'/**': {'scenario': 'sequential', 'duration_s': duration}})


@pytest.mark.parametrize('lockstep', [True, False])
def test_estop_engages_at_once_latches_and_resets(tmp_path, ros_env, lockstep):
    import rclpy
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from exo_rmrctc.ros.estop import ESTOP_QOS
    if lockstep:
        config = load_config(overrides={'/**': {'scenario': 'sequential', 'lockstep': True,
                                                'duration_s': 6.0}})
    else:
        config = _realtime(6.0)
    events, state = {}, {}

    def ready(node):
        # every subscriber of the e-stop and both reset services matched: on a fast host a
        # lockstep second of sim time passes in a fraction of a wall second, less than
        # discovery may take
        matched = state['pub'].get_subscription_count()
        return (matched > 0 and matched == node.count_subscribers('/exo/estop')
                and all(c.service_is_ready() for c in state['reset']))

    def during(graph, node, elapsed):
        if 'pub' not in state:          # first called before the plant starts
            state['pub'] = node.create_publisher(Bool, '/exo/estop', ESTOP_QOS)
            state['reset'] = [node.create_client(Trigger, f'/{n}/reset_estop')
                              for n in ('plant_simulator', 'joint_controller')]
        if 'on' not in events:
            if elapsed >= 1.0 and ready(node):
                events['on'], state['on_s'] = time.time_ns(), elapsed
                state['pub'].publish(Bool(data=True))
        elif elapsed >= state['on_s'] + 0.5 and 'off' not in events:
            state['pub'].publish(Bool(data=False))      # released, but still latched ...
            events['off'] = time.time_ns()
        elif elapsed >= state['on_s'] + 1.5 and 'reset' not in events:
            events['reset'] = time.time_ns()            # ... until the reset
            state['futures'] = [c.call_async(Trigger.Request()) for c in state['reset']]
            if lockstep:
                # /diagnostics come once a wall second, and a fast host runs the rest of the
                # run in less: wait here (the plant stops at its duration) for the answers
                # and a round of diagnostics that follows them
                end = time.monotonic() + 10.0
                while time.monotonic() < end and not all(f.done() for f in state['futures']):
                    rclpy.spin_once(node, timeout_sec=0.05)
                end = time.monotonic() + 1.5
                while time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.05)

    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lambda *_: None)
    assert all(code == 0 for code in info.codes.values()), info.codes
    assert 'futures' in state, f'the e-stop sequence did not finish: {sorted(events)}'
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
        # publish (from the normal-priority launcher) to applied torque: the e-stop's
        # latency plus at most one cycle (bench/bench_estop.py prints the latency); the bound
        # leaves room for the host's stalls (bench/bench_host_stalls.py prints them)
        assert delay < 0.5, delay
        print(f'e-stop: engaged {delay * 1e3:.1f} ms after it was published')
        latched = (t_abs > t_abs[first]) & (t_abs < reset)
        assert safe[latched].mean() > 0.95     # through the release, until the reset
        # control again after the reset, unless the host then fell so far behind that the
        # watchdogs sent the leg to safe torque again (seen on slow days); such safe torque
        # must be reported as a watchdog's
        late = np.flatnonzero(safe & (t_abs > reset + 0.5))
        if late.size:
            plant, ctrl = diag['plant_simulator'], diag['joint_controller']
            assert (int(plant['command_timeouts']) > 0 or int(plant['safe_mode_entries']) > 1
                    or int(ctrl['safe_mode_entries']) > 1), (
                f'{late.size} rows of safe torque from 0.5 s after the reset, the first at '
                f'{[round(t_abs[k] - reset, 4) for k in late[:5]]} s', plant, ctrl)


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
    # killed once its bag holds complete chunks of states (the plant publishes its paused
    # state); the deadline only ends a test whose recorder never records
    seen = wait_recorded(bag)
    assert seen > 500, f'the recorder wrote {seen} /joint_states in 120 s'
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(10)
    with open(bag, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:         # noqa: BLE001 - the torn end
            summary = None
    assert summary is None                                # not finalised ...
    messages = list(read_messages(bag, ['/joint_states']))
    assert len(messages) >= seen                          # ... yet it reads back
    recovered = tmp_path / 'recovered.mcap'
    done = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'recover', str(bag),
                           str(recovered)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with open(recovered, 'rb') as f:
        summary = make_reader(f).get_summary()
        f.seek(0)
        records = {r.name: dict(r.metadata) for r in make_reader(f).iter_metadata()}
    assert summary is not None and summary.statistics.message_count >= len(messages)
    # a rosbag2 record for what the recovered file holds, as a finalised bag has
    import yaml
    info = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert info['message_count'] == summary.statistics.message_count
    assert info['custom_data'] == {}              # the killed recorder never wrote its own


def test_garbage_on_every_input_is_counted_and_changes_nothing(tmp_path, ros_env):
    # In lockstep, so that the verdict does not depend on the host's speed: garbage is
    # dropped before it reaches any computation, so the run equals the offline simulator
    # as it does without the flood. The container without its bus: with it, a topic the
    # container publishes itself is taken from the bus, and the flood's would not be heard
    # (ros/local_bus.py). The flood lasts 0.6 s of wall time after the first state, at
    # 4000 messages/s at most: 2400 messages, of which about 760 on the busiest topic
    # (/joint_states takes 6 of the 19 kinds). That is fewer than the 1000 a subscription
    # keeps, so however far behind a slow host leaves a node, no message is overwritten in
    # its queue before the node takes it, and every one can be counted. The 28 s scenario
    # would have to run 46 times faster than real time to end within the flood; lockstep is
    # far slower (bench/bench_graph.py prints its speed), so the run outlasts the flood.
    counts = tmp_path / 'sent.json'
    flooder = subprocess.Popen([sys.executable, str(ROOT / 'test/processes/flood.py'), '--seconds',
                                '0.6', '--rate', '4000', '--wait', '0', '--out', str(counts)],
                               env=ros_env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.STDOUT, start_new_session=True)
    duration = 28.0
    config = load_config(overrides={'/**': {'scenario': 'sequential', 'lockstep': True,
                                            'duration_s': duration}})
    try:
        bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                              domain_id=int(ros_env['ROS_DOMAIN_ID']),
                              progress=lambda *_: None, bus=False)
        assert flooder.poll() is not None, 'the run ended before the flood did'
        assert flooder.wait(30) == 0
    finally:
        if flooder.poll() is None:
            os.killpg(flooder.pid, signal.SIGKILL)
            flooder.wait(5)
    assert all(code == 0 for code in info.codes.values()), info.codes     # nothing crashed
    report = json.loads(counts.read_text())
    assert report['acked'], 'the graph never acknowledged all of the flood'
    print(f"garbage: {report['messages']} messages in {report['seconds']:.2f} s "
          f"({report['messages'] / report['seconds']:.0f} per s; 4000 asked for)")
    # every kind of garbage went out, each dropped and counted by the node it was sent to
    sent_kinds = {(topic, reason) for topic, reasons in report['sent'].items()
                  for reason, n in reasons.items() if n > 0}
    assert sent_kinds == {(topic, reason) for topic, reason, _msg in garbage_kinds(0.0)}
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
    # ... and changed nothing: the run is the offline simulator's, step for step
    result = read_run(bag)
    assert result.meta['dropped_messages'] >= sum(report['sent']['/joint_states'].values())
    offline = simulate(build_setup(load_config(overrides={'/**': {'scenario': 'sequential'}})),
                       'rmrctc', duration=duration)
    assert len(result.t) == len(offline.t)
    for name in ('q', 'qd', 'q_model', 'tau_cmd'):
        np.testing.assert_allclose(getattr(result, name)[:-1], getattr(offline, name)[:-1],
                                   atol=1e-9, rtol=0, err_msg=name)


def _rows_off_safe_torque(result, rows, kill, damping, limit):
    """What a failure needs to be traced: each row that is not the safe torque, with its
    time after the kill, its span, the torque applied, the damping law's, and the velocity
    around it."""
    from exo_rmrctc.core.safety.supervisor import damping_torque
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    lines = [f'{rows.sum()} of the held rows are not the safe torque:']
    for k in np.flatnonzero(rows)[:5]:
        lines.append(
            f'  row {k}: {t_abs[k] - kill:.4f} s after the kill, spans '
            f'{(t_abs[k + 1] - t_abs[k]) * 1e3:.2f} ms; applied {result.tau_applied[k]}, '
            f'law {damping_torque(result.qd[k], damping, limit)}; qd k-1..k+2 '
            f'{result.qd[max(0, k - 1):k + 3].tolist()}')
    return '\n'.join(lines)


@pytest.mark.flaky(reruns=2, reruns_delay=2)
def _wait_for_commands(node, then_s, timeout_s=120.0):
    """Spin node until /effort_controller/commands come (a restarted controller's, which a
    loaded host starts in seconds), then then_s more: the run goes on until they did."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.io import topics
    from exo_rmrctc.ros.qos import input_profile
    heard = []
    sub = node.create_subscription(Float64MultiArray, topics.COMMANDS, heard.append,
                                   input_profile(topics.COMMANDS), raw=True)
    deadline = time.monotonic() + timeout_s
    while not heard:
        assert time.monotonic() < deadline, f'no command within {timeout_s:g} s of the restart'
        rclpy.spin_once(node, timeout_sec=0.1)
    until = time.monotonic() + then_s
    while time.monotonic() < until:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_subscription(sub)


def test_kill_9_of_the_joint_controller_then_a_restart(tmp_path, ros_env):
    config = _realtime(20.0)
    timeout = config['plant_simulator']['command_timeout_s']
    ramp_s = max(config['plant_simulator']['resume_ramp_s'],
                 config['joint_controller']['resume_ramp_s'])
    events = {}

    def during(graph, node, elapsed):
        if elapsed >= 2.0 and 'kill' not in events:
            graph.kill('joint_controller')
            events['kill'] = time.time_ns()
        elif elapsed >= 4.0 and 'restart' not in events:
            # at normal priority, as a supervisor would restart it: started at SCHED_FIFO
            # its CPU-bound start-up ran ahead of every normal task (docs/safety.md)
            graph.start([('joint_controller',)])
            events['restart'] = time.time_ns()
            _wait_for_commands(node, 1.0)

    # the controller in a process of its own, which kill -9 takes down alone
    groups = (('recorder', 'plant_simulator', 'model_node', 'trajectory_publisher'),
              ('joint_controller',))
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lambda *_: None, groups=groups)
    assert all(code == 0 for code in info.codes.values()), info.codes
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
    # within the command timeout of the last command, plus the plant's next cycle: the
    # watchdog is read once per cycle, so a host that stalls the plant's cycles delays it by
    # as much as the longest period the plant reports
    plant = last_diagnostics(bag)['plant_simulator']
    cycle = max(0.03, float(plant['period_max_ms']) * 1e-3)
    assert engaged <= timeout + cycle, (engaged, plant)
    # ... and held until the restarted controller's commands arrive
    resumed = np.flatnonzero((ts > restart) & ~safe)
    assert resumed.size, 'the restarted controller never commanded'
    first = resumed[0]
    held = (ts > ts[after[0]]) & (ts < ts[first])
    # A row that spans a stall of the plant's loop holds several of its steps, each with the
    # damping law at the velocity that step started from (core.loops.plant.PlantLoop.cycle). Those
    # velocities are not in the bag and can lie beyond the recorded ones: in an end-stop
    # impact, or at a turn of the velocity within the stall (seen in a stall of a few periods
    # on one CPU). Such a row is judged by the law's bound instead, at the
    # fastest velocity the row can have reached: the fastest recorded in the held period, or
    # around the row (k-1 .. k+2) that plus the change over those samples. A controller's
    # command differs from the damping law by far more.
    period = config['plant_simulator']['base_period_s']
    one_step = np.diff(t_abs) < 1.5 * period
    assert safe[held & one_step].all(), _rows_off_safe_torque(
        result, held & one_step & ~safe, kill, damping, limit)
    qd = result.qd
    padded = np.concatenate([qd[:1], qd, qd[-1:]])
    around = np.stack([padded[:-3], padded[1:-2], padded[2:-1], padded[3:]])   # k-1 .. k+2
    reach = np.maximum(np.abs(qd[:-1][held]).max(axis=0),
                       np.abs(around).max(axis=0) + np.ptp(around, axis=0))
    bound = damping * reach + 1e-6
    over = held & ~one_step & np.any(np.abs(result.tau_applied[:-1]) > bound, axis=1)
    assert not over.any(), _rows_off_safe_torque(result, over, kill, damping, limit)
    print(f'killed controller: restarted process commanding {ts[first] - restart:.2f} s '
          'after its start')
    # the leg comes to rest under the damping
    last = (t_abs > restart - 0.3) & (t_abs < restart)
    early = (t_abs > kill) & (t_abs < kill + 0.3)
    assert np.abs(result.qd[last]).max() < max(0.3, 0.5 * np.abs(result.qd[early]).max())
    # the restart ramps in: no torque step while the commands blend in from the safe torque
    step = np.abs(np.diff(result.tau_applied, axis=0)).max(axis=1)
    ramp = (ts >= ts[first]) & (ts < ts[first] + ramp_s)
    normal = np.nanmax(step[(ts > kill - 1.5) & (ts < kill)])
    print(f'killed controller: largest torque step per period {np.nanmax(step[ramp]):.2f} N m '
          f'during the resume ramp, {np.nanmax(step[ts >= ts[first]]):.2f} N m after it (the '
          f'recovery; end-stop contacts), {normal:.2f} N m in normal tracking')
    assert np.nanmax(step[ramp]) < RESUME_STEP_BOUND
    # and the sagged leg is brought back to the reference, unless the host then fell so far
    # behind that commands timed out again (the kill is the one expected timeout): that must
    # be reported
    error = np.degrees(np.abs(result.error)).max(axis=1)
    assert ts[first] < t_abs[-1] - 4.0, 'too late a restart to judge the tracking'
    if int(plant['command_timeouts']) <= 1:
        # (rows across a gap in the recording carry no error: NaN, left out)
        late = error[(t_abs > t_abs[-1] - 2.0) & ~np.isnan(error)]
        assert late.size > 200 and late.max() < 5.0, plant
    else:
        assert int(plant['safe_mode_entries']) >= int(plant['command_timeouts']), plant


STALLS = 5             # SIGSTOP / SIGCONT of a node's process, one after another
STALL_S = 2.0          # s each lasts: far beyond every input's timeout, beyond LOST_AFTER_S
STALL_EVERY_S = 4.0    # s from one stop to the next: the ramp back and a report between
# N m per period: the largest change of the applied torque over the ramp back after a stall
STALL_STEP_BOUND = 3.0


def _stall(node, stalls, every_s):
    """run_graph's `during` that stops the process of `node` (SIGSTOP) for STALL_S and
    continues it (SIGCONT), STALLS times, every_s apart from 2 s in; each stall's
    (stop, continue) time.time_ns() is appended to stalls."""
    state = {}

    def during(graph, _node, elapsed):
        pid = next(p for p in graph.processes if node in p.nodes).popen.pid
        if 'stopped' in state:
            if time.time_ns() - state['stopped'] >= STALL_S * 1e9:
                os.kill(pid, signal.SIGCONT)
                stalls.append((state.pop('stopped'), time.time_ns()))
        elif len(stalls) < STALLS and elapsed >= 2.0 + len(stalls) * every_s:
            os.kill(pid, signal.SIGSTOP)
            state['stopped'] = time.time_ns()
    return during


def _stalled_run(tmp_path, ros_env, node, every_s=STALL_EVERY_S):
    """The sequential scenario in real time with `node` in a process of its own and the
    other nodes in one container, `node` stalled by _stall every every_s:
    (config, bag, stalls)."""
    config = _realtime(3.0 + STALLS * every_s)
    stalls = []
    others = tuple(n for n in ('recorder', 'plant_simulator', 'model_node',
                               'trajectory_publisher', 'joint_controller') if n != node)
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']),
                          during=_stall(node, stalls, every_s),
                          progress=lambda *_: None, groups=(others, (node,)))
    assert all(code == 0 for code in info.codes.values()), info.codes
    assert len(stalls) == STALLS, stalls
    return config, bag, stalls


def _judged_safe(result, safe, k, damping, period):
    """Whether row k was the safe torque: a row of one period, by the damping law at its
    velocity (safe_torque_rows); a row that spans a stall (the plant integrates up to
    MAX_STEP periods in it, each on the law at the velocity that step started from, which
    the bag does not hold), within the law's bound at the fastest velocity about the row:
    the fastest recorded from k-2 to k+2, plus their range."""
    if result.t[k + 1] - result.t[k] < 1.5 * period:
        return bool(safe[k])
    around = result.qd[max(0, k - 2):k + 3]
    reach = np.abs(around).max(axis=0) + np.ptp(around, axis=0)
    return bool(np.all(np.abs(result.tau_applied[k]) <= damping * reach + 1e-6))


def test_a_stalled_plant_applies_no_command_older_than_the_timeout(tmp_path, ros_env):
    # The plant in a process of its own, stopped (SIGSTOP) for STALL_S and continued, STALLS
    # times. A command it took from its queue after the stall was received before it: stale
    # by then. The leg gets the safe torque over the stall's row and after it, until fresh
    # commands ramp in; the plant's next reports say the commands were lost, by their age.
    # Each stall begins under control, so the one before it was recovered from, and no
    # following-error fault follows one.
    config, bag, stalls = _stalled_run(tmp_path, ros_env, 'plant_simulator')
    timeout = config['plant_simulator']['command_timeout_s']
    ramp_s = config['plant_simulator']['resume_ramp_s']
    period = config['plant_simulator']['base_period_s']
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    damping = np.asarray(config['plant_simulator']['safe_damping'])
    limit = np.asarray(config['plant_simulator']['effort_limit'])
    safe = safe_torque_rows(result, damping, limit)
    step = np.abs(np.diff(result.tau_applied, axis=0)).max(axis=1)
    diagnostics = [s for s in statuses(bag) if s[1] == 'plant_simulator']
    for n, (stop_ns, cont_ns) in enumerate(stalls):
        stop, cont = stop_ns * 1e-9, cont_ns * 1e-9
        # k: the first state after the stall; row k - 1 spans it
        k = int(np.flatnonzero((t_abs[1:] > stop) & (np.diff(t_abs) > 0.5 * STALL_S))[0]) + 1
        before, over, after = result.tau_applied[k - 2:k + 1, 0]
        print(f'stall {n + 1}: hip torque {before:.2f} N m before it, {over:.2f} N m over '
              f'its row, {after:.2f} N m at the first state after it (safe torque rows: '
              f'{safe[k - 2]}, {safe[k - 1]}, {safe[k]})')
        # control before it: the commands came back after the stall before
        assert not safe[k - 2], f'stall {n + 1}: the safe torque already before it'
        for row in (k - 1, k):
            assert _judged_safe(result, safe, row, damping, period), (
                f'stall {n + 1}: row {row - k} after it applied {result.tau_applied[row]}, '
                f'no safe torque (velocity {result.qd[row]}); before it '
                f'{result.tau_applied[k - 2]}')
        # then the ramp back: from the safe torque, with no step
        back = k + int(np.flatnonzero(~safe[k:])[0])
        ramp = slice(back - 1, back + int(round(ramp_s / period)))
        assert np.nanmax(step[ramp]) <= STALL_STEP_BOUND, (n, np.nanmax(step[ramp]))
        print(f'stall {n + 1}: commands back {t_abs[back] - cont:.3f} s after SIGCONT, '
              f'largest torque step of the ramp {np.nanmax(step[ramp]):.2f} N m')
        # ... and the plant's reports name the commands: ERROR, by the last one's age (from
        # the stop on: the continued plant can report before this process has noted SIGCONT)
        named = [s for s in diagnostics if stop_ns <= s[0] <= cont_ns + 2.5e9
                 and s[2] == 'ERROR' and 'commands lost' in s[3]]
        assert named, [s for s in diagnostics if s[0] >= stop_ns][:4]
        print(f'stall {n + 1}: {named[0][3]!r}')
    plant = last_diagnostics(bag)['plant_simulator']
    print(f"stale commands refused {plant['commands_stale']}, command timeouts "
          f"{plant['command_timeouts']} (timeout {timeout * 1e3:.0f} ms)")
    assert int(plant['command_timeouts']) >= len(stalls), plant
    controller = last_diagnostics(bag)['joint_controller']
    assert controller['following_error_faults'] == '0', controller


@pytest.mark.parametrize('node, downstream, names', [
    ('joint_controller', 'plant_simulator', 'commands lost'),
    ('model_node', 'joint_controller', 'model ticks')])
def test_a_stalled_controller_or_model_node_is_named_and_control_resumes(tmp_path, ros_env,
                                                                         node, downstream,
                                                                         names):
    # The joint controller's or the model node's process stopped (SIGSTOP) for STALL_S and
    # continued, STALLS times. The node downstream names what it misses (the plant its
    # commands, the controller its model ticks, holding the safe torque); the stalled node,
    # once it runs, names its own process; the torque comes back with no step above
    # STALL_STEP_BOUND over the resume and its ramp; the controller reports OK again before
    # the next stall; no following-error fault is raised.
    config, bag, stalls = _stalled_run(tmp_path, ros_env, node)
    ramp_s = config['plant_simulator']['resume_ramp_s']
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    # per period: a row after a delayed cycle of the plant's own host holds that many
    # periods' change
    periods = np.maximum(1.0, np.round(np.diff(t_abs) / config['/**']['base_period_s']))
    step = np.abs(np.diff(result.tau_applied, axis=0)).max(axis=1) / periods
    reports = statuses(bag)
    for n, (stop_ns, cont_ns) in enumerate(stalls):
        cont = cont_ns * 1e-9
        until_ns = stalls[n + 1][0] if n + 1 < len(stalls) else np.inf
        resume = (t_abs[1:] >= cont) & (t_abs[1:] <= cont + ramp_s + 0.5)
        assert resume.any(), f'stall {n + 1}: no state after it'
        largest = float(np.nanmax(step[resume]))
        assert largest <= STALL_STEP_BOUND, (n, largest)
        soon = [r for r in reports if stop_ns <= r[0] <= cont_ns + 2.5e9]
        missed = [r for r in soon if r[1] == downstream and r[2] in ('WARN', 'ERROR')
                  and names in r[3]]
        assert missed, [r for r in soon if r[1] == downstream]
        own = [r for r in soon if r[1] == node and r[2] == 'ERROR'
               and 'this process did not run for' in r[3]]
        assert own, [r for r in soon if r[1] == node]
        healthy = [r for r in reports if cont_ns <= r[0] < until_ns
                   and r[1] == 'joint_controller' and r[2] == 'OK']
        assert healthy, f'stall {n + 1}: the controller not OK again before the next one'
        print(f'stall {n + 1}: largest torque step over the resume {largest:.2f} N m; '
              f'controller OK {(healthy[0][0] - cont_ns) * 1e-9:.2f} s after SIGCONT; '
              f'{downstream} {missed[0][3]!r}; {node} {own[0][3]!r}')
    controller = last_diagnostics(bag)['joint_controller']
    assert controller['following_error_faults'] == '0', controller
