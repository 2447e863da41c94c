"""What an operator relies on, on the real node graph with real signals and messages: a
crashed node leaves the others running (and respawns when asked), a killed launcher leaves
no node behind, the heartbeat, the I^2 t guard, the operating modes and the diagnostic
levels (docs/safety.md). Every test runs in its own domain and stops every process it
started, even on failure."""
import os
import pathlib
import signal
import subprocess
import sys
import time

from conftest import wait_recorded
import numpy as np
import pytest

from exo_rmrctc.analysis.metrics import safe_torque_rows
from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.analysis.report import statuses
from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.io import node_table as table
from exo_rmrctc.io.mcap_ros2 import metadata_records
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.launcher.graph_run import run_graph

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]

SEPARATE = tuple((name,) for name in table.graph_names())


def _realtime(duration, scenario='sequential', **plant):
    return load_config(packaged('realtime.yaml'), overrides={
        '/**': {'scenario': scenario, 'duration_s': duration}, 'plant_simulator': plant})


def _kill(graph, name):
    """SIGKILL the process of node `name` as a crash would: the launcher finds out itself."""
    for p in graph.processes:
        if name in p.nodes:
            os.killpg(p.popen.pid, signal.SIGKILL)


def _killer(schedule):
    """A during() that kills each node of schedule [(elapsed s, node)] once, and records the
    wall time of each kill."""
    done = {}

    def during(graph, _node, elapsed):
        for at, name in schedule:
            if elapsed >= at and name not in done:
                _kill(graph, name)
                done[name] = time.time_ns() * 1e-9
    return during, done


def _of(found, node, after_s=-np.inf):
    return [(t * 1e-9, level, message) for t, name, level, message in found
            if name == node and t * 1e-9 > after_s]


def test_each_crashed_node_leaves_the_others_running(tmp_path, ros_env):
    config = _realtime(12.0)
    during, killed = _killer([(2.0, 'joint_controller'), (4.0, 'model_node'),
                              (6.0, 'trajectory_publisher'), (9.0, 'recorder')])
    lines = []
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lines.append, groups=SEPARATE)
    # one line per crash, no traceback; the run is failed, the others stopped cleanly
    assert [c['process'] for c in info.crashes] == ['joint_controller', 'model_node',
                                                    'trajectory_publisher', 'recorder']
    assert all(c['how'] == 'signal SIGKILL' and not c['respawned'] for c in info.crashes)
    assert info.failed and set(info.codes) == {'plant_simulator'}, info.codes
    assert info.codes['plant_simulator'] == 0
    crash_lines = [line for line in lines if ' ended (' in line]
    assert len(crash_lines) == 4 and 'the others run on' in crash_lines[0], lines
    # the killed recorder's bag was recovered up to its last chunk, and reads
    assert (tmp_path / 'run.torn.mcap').exists()
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    # the plant ran on after the controller died: safe torque, and said so
    p = config['plant_simulator']
    safe = safe_torque_rows(result, p['safe_damping'], p['effort_limit'])
    after = (t_abs[:-1] > killed['joint_controller'] + p['command_timeout_s'] + 0.1)
    assert after.sum() > 1000 and safe[after].mean() > 0.99
    # (a report made within the command timeout of the kill is still the running plant's)
    plant = _of(statuses(bag), 'plant_simulator',
                killed['joint_controller'] + p['command_timeout_s'] + 0.1)
    assert plant and all(level in ('WARN', 'ERROR') for _t, level, _m in plant), plant
    assert plant[-1][1] == 'ERROR' and 'commands lost' in plant[-1][2], plant


def test_crashed_nodes_respawn_and_tracking_resumes(tmp_path, ros_env):
    config = _realtime(26.0)
    during, killed = _killer([(2.0, 'joint_controller'), (7.0, 'model_node'),
                              (12.0, 'plant_simulator')])
    lines = []
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lines.append, groups=SEPARATE,
                          respawn=('joint_controller', 'model_node', 'plant_simulator'))
    assert [c['process'] for c in info.crashes] == ['joint_controller', 'model_node',
                                                    'plant_simulator'], lines
    assert all(c['respawned'] for c in info.crashes) and info.failed
    assert all(code == 0 for code in info.codes.values()), info.codes
    assert len(info.codes) == len(SEPARATE)
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    error = np.degrees(np.abs(result.error)).max(axis=1)
    late = error[(t_abs > t_abs[-1] - 2.0) & ~np.isnan(error)]
    assert late.size > 500 and late.max() < 5.0, (late.max(), lines)
    # the respawned plant started from the first pose; the controller took it from there
    assert any('plant_simulator respawned and started again' in line for line in lines)


def _node_processes(launcher_pid):
    """pids of the processes whose environment names launcher_pid as their launcher."""
    marker = f'{table.PARENT_ENV}={launcher_pid}'.encode()
    found = []
    for proc in pathlib.Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if marker in (proc / 'environ').read_bytes().split(b'\0'):
                found.append(int(proc.name))
        except OSError:
            continue
    return found


@pytest.mark.parametrize('separate', [False, True])
def test_a_killed_launcher_leaves_no_node_and_a_complete_bag(tmp_path, ros_env, separate):
    bag = tmp_path / 'run.mcap'
    cmd = [sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--duration', '120', '--bag',
           str(bag), '--no-figures', '--domain-id', ros_env['ROS_DOMAIN_ID'],
           *(['--separate'] if separate else [])]
    log = open(tmp_path / 'launcher.log', 'w')
    launcher = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=ros_env,
                                start_new_session=True)
    try:
        assert wait_recorded(bag, count=1000) > 1000
        nodes = _node_processes(launcher.pid)
        assert len(nodes) == (len(SEPARATE) if separate else 1), nodes
        os.kill(launcher.pid, signal.SIGKILL)
        launcher.wait(5)
        deadline = time.monotonic() + 2.0
        while _node_processes(launcher.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = _node_processes(launcher.pid)
        assert not left, f'node processes left 2 s after the launcher: {left}'
    finally:
        for pid in _node_processes(launcher.pid):
            os.kill(pid, signal.SIGKILL)
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
        log.close()
    # the recorder closed its bag: the counts that close() writes are there, and it reads
    recording = dict(metadata_records(bag))['exo_rmrctc_recording']
    assert any(key.startswith('received') for key in recording), recording
    assert read_run(bag).t.size > 1000


def _device(ros_env, log):
    """The operator device, as a user runs it: `exo-rmrctc estop heartbeat` at 100 Hz."""
    return subprocess.Popen([sys.executable, '-m', 'exo_rmrctc.cli', 'estop', 'heartbeat',
                             '--rate', '100', '--domain-id', ros_env['ROS_DOMAIN_ID']],
                            stdout=log, stderr=subprocess.STDOUT, env=ros_env,
                            start_new_session=True)


def test_a_heartbeat_that_stops_means_the_safe_torque_within_its_timeout(tmp_path, ros_env):
    import rclpy
    from std_srvs.srv import Trigger

    from exo_rmrctc.io import topics
    timeout = 0.2
    # every joint moving (at rest, a hanging leg's control torque is near the damping law's,
    # and a row could pass for either)
    config = _realtime(10.0, 'simultaneous', heartbeat_timeout_s=timeout)
    state = {}
    log = open(tmp_path / 'device.log', 'w')
    devices = [_device(ros_env, log)]            # beating before the graph starts

    def during(_graph, node, elapsed):
        if 'beating' not in state:          # before the plant starts: the device is there
            deadline = time.monotonic() + 60.0
            while node.count_publishers(topics.HEARTBEAT) == 0:
                assert time.monotonic() < deadline, 'the heartbeat device never appeared'
                rclpy.spin_once(node, timeout_sec=0.1)
            time.sleep(0.5)                 # its beats reach the plant
            state['beating'] = True
        if elapsed >= 3.0 and 'killed' not in state:
            # the device dies: its beats stop, and no false is sent
            os.killpg(devices[0].pid, signal.SIGKILL)
            state['killed'] = time.time_ns() * 1e-9
        elif elapsed >= 4.0 and len(devices) == 1:
            devices.append(_device(ros_env, log))        # a device beats again
        elif (elapsed >= 6.5 and not getattr(state.get('reset'), 'success', False)
              and time.monotonic() >= state.get('retry_at', 0.0)):
            # the reset, once the new device's beats reach the plant: a process that starts
            # takes seconds on a loaded host, and the plant refuses a reset without a beat
            client = node.create_client(Trigger, '/plant_simulator/reset_estop')
            assert client.wait_for_service(timeout_sec=5.0)
            future = client.call_async(Trigger.Request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
            state['reset_at'] = time.time_ns() * 1e-9
            state['reset'] = future.result()
            state['retry_at'] = time.monotonic() + 0.25

    try:
        bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                              domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                              progress=lambda *_: None)
    finally:
        for device in devices:
            if device.poll() is None:
                os.killpg(device.pid, signal.SIGKILL)
            device.wait(5)
        log.close()
    assert not info.failed and state['reset'].success, state['reset'].message
    result = read_run(bag)
    t_abs = (result.t + result.meta['t0_ns'] * 1e-9)[:-1]
    p = config['plant_simulator']
    safe = safe_torque_rows(result, p['safe_damping'], p['effort_limit'])
    kill = state['killed']
    # controlled while the device beat (the 1.5 s before the kill, 3 s into the run: the
    # bag's first seconds are the paused leg's, before the plant's start)
    beating = (t_abs > kill - 1.5) & (t_abs < kill)
    assert beating.sum() > 1000 and safe[beating].mean() < 0.05, safe[beating].mean()
    first = np.flatnonzero((t_abs > kill) & safe)
    assert first.size, 'the plant never applied the safe torque'
    # the device's last beat, as the recorder received it (the plant received it within a
    # few ms of that, on the same host)
    beats = [log_ns * 1e-9 for _t, _ty, log_ns, _p, _d in read_messages(bag, [topics.HEARTBEAT])]
    last = max(b for b in beats if b <= kill)
    engaged = t_abs[first[0]] - last
    around = (t_abs > kill - 1) & (t_abs < kill + 1)
    cycle = max(0.03, np.diff(t_abs[around]).max())
    print(f'heartbeat: safe torque {engaged * 1e3:.0f} ms after the last beat, '
          f'{(t_abs[first[0]] - kill) * 1e3:.0f} ms after the device was killed (timeout '
          f'{timeout * 1e3:.0f} ms)')
    # not before the timeout since the last beat, and within the timeout and one plant cycle
    assert timeout - 0.005 <= engaged <= timeout + cycle, (engaged, cycle)
    # held while it was away, and after it beat again until the reset
    held = (t_abs > t_abs[first[0]] + 0.01) & (t_abs < state['reset_at'] - 0.01)
    assert safe[held].mean() > 0.99
    plant = _of(statuses(bag), 'plant_simulator')
    assert any(level == 'ERROR' and 'heartbeat lost' in m for _t, level, m in plant), plant
    # then control resumes (a ramp) and the leg is driven again
    resumed = (t_abs > state['reset_at'] + 0.5)
    assert resumed.sum() > 500 and safe[resumed].mean() < 0.05


def test_a_sustained_over_torque_warns_then_derates(tmp_path, ros_env):
    # hip flexion rated at 12 N m continuous with a 4 s time constant, warned of at 30 % of
    # it: the simultaneous protocol's hip flexion torque (about 14 N m RMS) heats it past the
    # warning in about 1 s and past its rating 4 s later (in real time, so that the 1 Hz
    # reports see both)
    continuous = [50.0, 12.0, 20.0, 50.0, 13.3, 26.7, 13.3]
    config = load_config(packaged('realtime.yaml'), overrides={
        '/**': {'scenario': 'simultaneous', 'duration_s': 9.0},
        'plant_simulator': {'continuous_torque': continuous, 'thermal_time_constant_s': 4.0,
                            'thermal_warn_at': 0.3}})
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), progress=lambda *_: None)
    assert not info.failed
    plant = [(level, m) for _t, level, m in _of(statuses(bag), 'plant_simulator')]
    warned = [k for k, (level, m) in enumerate(plant) if 'thermal load near' in m]
    derated = [k for k, (level, m) in enumerate(plant) if 'derated' in m]
    assert warned and derated and warned[0] < derated[0], plant
    assert all(plant[k][0] == 'WARN' for k in derated + warned)
    # derated, the hip flexion's torque is clipped at its continuous torque
    applied = np.abs(read_run(bag).tau_applied[:-1, 1])      # (the last row has none)
    assert applied.max() > continuous[1]
    assert np.isclose(applied, continuous[1], rtol=0, atol=1e-9).sum() > 100


def _pushing_into_a_stop(q, command):
    """Rows (bool) where some joint is where the plant's range guard fades its torque (past
    FADE_FROM of the stop margin beyond its range) and its command pushes further out."""
    from exo_rmrctc.core.model.kinematics import position_limits
    from exo_rmrctc.core.model.kinematics import STOP_MARGIN_DEG
    from exo_rmrctc.core.safety.actuator_guard import FADE_FROM
    lower, upper = position_limits()
    fade = FADE_FROM * np.radians(STOP_MARGIN_DEG)
    return np.any(((q < lower - fade) & (command < 0)) | ((q > upper + fade) & (command > 0)),
                  axis=1)


def test_each_mode_gives_the_plant_its_torque(tmp_path, ros_env):
    import rclpy
    from std_srvs.srv import Trigger
    config = _realtime(12.0)
    switches = [(2.0, 'zero_torque'), (4.0, 'gravity_compensation'), (6.0, 'hold'),
                (9.0, 'track')]
    at = {}

    def during(_graph, node, elapsed):
        for when, mode in switches:
            if elapsed >= when and mode not in at:
                client = node.create_client(Trigger, f'/joint_controller/set_mode/{mode}')
                assert client.wait_for_service(timeout_sec=5.0)
                future = client.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
                assert future.result().success, future.result().message
                at[mode] = time.time_ns() * 1e-9

    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lambda *_: None)
    assert not info.failed
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    ramp = config['joint_controller']['resume_ramp_s'] + 0.05
    model = build_setup(config).model            # the controller's model: its G_hat

    def span(mode, end):
        # the next switch is taken at a state before its service's answer returns
        return (t_abs > at[mode] + ramp) & (t_abs < end - 0.05)
    zero = span('zero_torque', at['gravity_compensation'])
    assert zero.sum() > 1000 and np.abs(result.tau_applied[zero]).max() < 1e-9
    grav = np.flatnonzero(span('gravity_compensation', at['hold']))
    # each command answers a state up to a few periods before it is applied (the round trip,
    # and the host's delays): compare with the G_hat of the nearest of the states before it
    back = 5
    gravity = np.array([model.gravity(q) for q in result.q])
    assert grav.size > 1000 and grav[0] >= back
    # the leg keeps the speed it fell with under zero torque, and can coast into a stop: there
    # the plant's range guard fades a torque that pushes into the stop (its own rule, not the
    # mode's), so those rows only show it never adds to the command
    faded = _pushing_into_a_stop(result.q[grav], result.tau_cmd[grav])
    assert np.all(np.abs(result.tau_applied[grav][faded])
                  <= np.abs(result.tau_cmd[grav][faded]) + 1e-9)
    kept = grav[~faded]
    assert kept.size > 500
    nearest = np.min([np.abs(result.tau_applied[kept] - gravity[kept - j]).max(axis=1)
                      for j in range(back + 1)], axis=0)
    assert nearest.max() < 0.05, nearest.max()
    hold = span('hold', at['track'])
    drift = np.degrees(np.abs(result.q[hold] - result.q[hold][0])).max()
    assert hold.sum() > 1000 and drift < 2.0, drift
    modes = [m for _t, name, _l, m in statuses(bag) if name == 'joint_controller']
    assert any('running (hold)' in m for m in modes), modes


def _near(t, when):
    """The rows from 50 ms before a switch's answer to 400 ms after it (its blend)."""
    return (t > when - 0.05) & (t < when + 0.4)


def test_two_switches_30_ms_apart_and_back_to_track_step_no_torque(tmp_path, ros_env):
    """`exo-rmrctc mode` twice 30 ms apart while tracking (gravity compensation, then hold
    during its blend), then back to track with the leg away from the model: every switch
    blends from the torque applied, the hold keeps the leg through the model's restart, and
    no period of the switches steps the torque by more than 3 N m; no following-error
    fault."""
    import rclpy
    from std_srvs.srv import Trigger
    config = _realtime(9.0)
    switches = {'first': 3.0, 'track': 5.5}
    at = {}

    def call(node, client):
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
        assert future.result().success, future.result().message
        return time.time_ns() * 1e-9

    def during(_graph, node, elapsed):
        if 'clients' not in at:
            at['clients'] = {mode: node.create_client(
                Trigger, f'/joint_controller/set_mode/{mode}')
                for mode in ('gravity_compensation', 'hold', 'track')}
            for client in at['clients'].values():
                assert client.wait_for_service(timeout_sec=10.0)
        clients = at['clients']
        if elapsed >= switches['first'] and 'gravity_compensation' not in at:
            sent = time.monotonic()
            at['gravity_compensation'] = call(node, clients['gravity_compensation'])
            time.sleep(max(0.0, sent + 0.030 - time.monotonic()))
            at['hold'] = call(node, clients['hold'])
        elif elapsed >= switches['track'] and 'track' not in at:
            at['track'] = call(node, clients['track'])

    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lambda *_: None)
    assert not info.failed and 'track' in at
    apart = at['hold'] - at['gravity_compensation']
    assert apart < 0.06, apart                       # the two answers, about 30 ms apart
    result = read_run(bag)
    t_abs = result.t + result.meta['t0_ns'] * 1e-9
    # the periods of the switches: from just before the first to the end of the return's
    # blend (its restart takes a model period or two, then resume_ramp_s). Outside them are
    # the tracking's own steps (at the end of a joint's cycle), with or without a switch.
    ramp = config['joint_controller']['resume_ramp_s']
    t = t_abs[1:-1]
    steps = np.abs(np.diff(result.tau_applied[:-1], axis=0)).max(axis=1)
    switching = (t > at['gravity_compensation'] - 0.05) & (t < at['track'] + ramp + 0.3)
    worst = np.flatnonzero(switching)[int(np.nanargmax(steps[switching]))]
    elsewhere = np.nanmax(steps[~switching & (t > at['gravity_compensation'] - 1.0)])
    print(f'modes: switches {apart * 1e3:.0f} ms apart; largest torque step while switching '
          f'{steps[worst]:.2f} N m at {t[worst] - at["gravity_compensation"]:+.3f} s from the '
          'first; around each: ' + ', '.join(
              f'{mode} {np.nanmax(steps[_near(t, at[mode])]):.2f}'
              for mode in ('gravity_compensation', 'hold', 'track'))
          + f'; elsewhere {elsewhere:.2f}')
    assert steps[worst] < 3.0, (steps[worst], t[worst] - at['gravity_compensation'])
    controller = last_diagnostics(bag)['joint_controller']
    assert int(controller['following_error_faults']) == 0, controller
    assert controller['operating_mode'] == 'track' and int(controller['mode_switches']) == 3
    assert int(controller['model_restarts']) >= 1    # the hold's pose was away from the model
    # the hold kept the leg through the restart: no safe torque from the first switch on
    p = config['plant_simulator']
    safe = safe_torque_rows(result, p['safe_damping'], p['effort_limit'])
    after = t_abs[:-1] > at['gravity_compensation']
    moving = np.abs(result.qd[:-1]).max(axis=1) > 0.05     # a still leg passes for either
    # (unless the plant says why: a loaded host that stalled the commands past its timeout)
    plant = last_diagnostics(bag)['plant_simulator']
    assert not np.any(safe[after & moving]) or int(plant['command_timeouts']) > 0, (
        np.flatnonzero(safe[after & moving])[:5], plant)
