"""The graph through a controller_manager's stand-ins (stand_in_controller_manager.py): the
joint controller's commands reach the simulated leg only through effort_controller (a
JointGroupEffortController, which holds the last command for ever) and topic-based hardware
(which sends it again at every cycle), and the states come back through
joint_state_broadcaster (stamped with the update time, from the hardware's last state). What
must still hold (docs/hardware.md): a killed or stopped joint controller leaves the leg the
safe torque, by its liveness, and a driver that stopped measuring is seen by the controller.
The times these take are bench/bench_liveness.py's figures."""
import os
import pathlib
import signal
import sys
import time

from conftest import node_command
import numpy as np
import pytest

from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.safety.supervisor import damping_torque

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
HERE = pathlib.Path(__file__).resolve().parent
PLANT_STATES = '/exo/plant/joint_states'
# s: the longest the test waits to hear what its verdict needs (a loaded host starts the
# graph late, compiles its kernels from a cold cache, and this node takes its states late)
HEARD_TIMEOUT_S = 90.0


def config():
    return load_config(packaged('realtime.yaml'), {
        '/**': {'scenario': 'sequential'},
        'plant_simulator': {'behind_controller_manager': True},
        'joint_controller': {'driver_liveness': True}})


def start_graph(tmp_path, ros_env, processes, test_node):
    """The plant behind the stand-in controller_manager, the reference nodes in a container
    and the joint controller in a process of its own; started as `exo-rmrctc start` does.
    Returns {name: Popen}."""
    params = tmp_path / 'params.yaml'
    params.write_text(config().to_yaml())
    started = {
        # the leg's states go to the hardware interface; joint_state_broadcaster alone
        # publishes /joint_states
        'plant': processes(node_command('plant_simulator', '--params-file', str(params),
                                        '-r', f'/joint_states:={PLANT_STATES}'),
                           ros_env, tmp_path / 'plant.log'),
        'manager': processes([sys.executable, str(HERE / 'stand_in_controller_manager.py'),
                              str(params)], ros_env, tmp_path / 'manager.log'),
        'reference': processes([sys.executable, '-m', 'exo_rmrctc.nodes.container',
                                'trajectory_publisher', 'model_node', '--ros-args',
                                '--params-file', str(params)], ros_env,
                               tmp_path / 'reference.log'),
        'controller': processes(node_command('joint_controller', '--params-file', str(params)),
                                ros_env, tmp_path / 'controller.log'),
    }
    # the plant's brakes once the joint controller runs (it has the model's ticks; before,
    # it sends the safe torque, and a leg let go would sag under it) and its commands reach
    # the leg through the controller_manager; then the trajectory, as `exo-rmrctc start`
    # does; called by name: `start` takes a graph whose /joint_states come first from the
    # broadcaster for one whose driver runs on its own
    _wait_until_controlled(test_node)
    for name in ('plant_simulator', 'trajectory_publisher'):
        _call_start(test_node, f'/{name}/start')
    return started


def _wait_until_controlled(node):
    """Spin node until the joint controller reports its mode running and topic-based
    hardware sends the leg a finite effort command (until the joint controller's first
    command, the effort controller holds NaN)."""
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from sensor_msgs.msg import JointState

    from exo_rmrctc.io import cdr
    from exo_rmrctc.io import topics
    from exo_rmrctc.ros.qos import input_profile
    heard = {}

    def on_command(data):
        _stamp, _names, _pos, _vel, effort = cdr.decode_joint_state(data)
        if heard.get('running') and len(effort) and np.isfinite(effort).all():
            heard['commanded'] = True

    def on_diagnostics(msg):
        for status in msg.status:
            mode = {v.key: v.value for v in status.values}.get('mode', '')
            if 'joint_controller' in status.name and mode.startswith('running'):
                heard['running'] = True
    subs = [node.create_subscription(JointState, topics.JOINT_COMMANDS, on_command,
                                     input_profile(topics.JOINT_COMMANDS), raw=True),
            node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 100)]
    deadline = time.monotonic() + HEARD_TIMEOUT_S
    while not heard.get('commanded'):
        assert time.monotonic() < deadline, (
            f'the joint controller did not run and command the leg within {HEARD_TIMEOUT_S:g} '
            f's: {heard}')
        rclpy.spin_once(node, timeout_sec=0.1)
    for sub in subs:
        node.destroy_subscription(sub)


def _call_start(node, service):
    import rclpy
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=120), service
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=30)
    assert future.done() and future.result().success, service


class Watch:
    """The test's own node: the leg's states as the plant publishes them (its effort is the
    torque it applied), the commands, and the last /diagnostics level per node."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from exo_rmrctc.io import cdr
        from exo_rmrctc.io import topics
        self.node = node
        self.rows, self.commands, self.levels = [], [], {}

        def on_state(data):
            # by its stamp (the plant's wall clock at the cycle): this node takes the states
            # late, in bursts
            stamp, _names, q, qd, tau = cdr.decode_joint_state(data)
            self.rows.append((stamp * 1e-9, np.array(qd), np.array(tau)))

        def on_command(data):
            self.commands.append((time.monotonic(), cdr.decode_float64_multi_array(data)[2]))

        def on_diagnostics(msg):
            for status in msg.status:
                self.levels[status.name] = (int.from_bytes(status.level, 'little')
                                            if isinstance(status.level, bytes)
                                            else int(status.level), status.message,
                                            {v.key: v.value for v in status.values})
        node.create_subscription(JointState, PLANT_STATES, on_state, 1000, raw=True)
        node.create_subscription(Float64MultiArray, topics.COMMANDS, on_command, 1000,
                                 raw=True)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 100)

    def spin(self, seconds):
        import rclpy
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.01)

    def spin_until(self, done, timeout=HEARD_TIMEOUT_S):
        """Spin until done() holds (or timeout s): what the verdicts need heard, whatever the
        host's speed."""
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            self.spin(0.1)

    def judged_after(self, p, since):
        """How many states stamped after `since` (s, the wall clock) safe_rows can judge."""
        return self.safe_rows(p, since)[1].size

    def safe_rows(self, p, since):
        """(stamps, whether each row's applied torque was the damping law) after `since`
        (s, the wall clock):
        each row's effort against -D qd at the previous row's velocity, within D times the
        velocity's change around it (analysis.metrics.safe_torque_rows' rule). Only the rows
        one period after the row before: after a state this node did not hear, or a cycle
        the plant's host delayed, the previous row's velocity is not the one the torque
        acted on, and the row cannot be judged."""
        # the rows from 10 ms before since on (each judged against the one before): the verdicts
        # look at the last seconds, and this runs at every spin of spin_until
        rows = [r for r in self.rows if r[0] > since - 0.01]
        if len(rows) < 2:
            return np.array([]), np.array([], dtype=bool)
        t = np.array([r[0] for r in rows])
        qd = np.array([r[1] for r in rows])
        tau = np.array([r[2] for r in rows])
        damping = np.asarray(p['safe_damping'])
        expected = damping_torque(qd[:-1], damping, p['effort_limit'])
        span = np.abs(np.diff(qd, axis=0))
        slack = damping * (span + np.vstack([span[1:], span[-1:]])) + 1e-6
        safe = np.all(np.abs(tau[1:] - expected) <= slack, axis=1)
        step = np.diff(t)
        keep = (t[1:] > since) & (step < 1.5 * np.median(step))
        return t[1:][keep], safe[keep]

    def plant(self):
        return next(v for name, v in self.levels.items() if 'plant_simulator' in name)

    def controller(self):
        return next(v for name, v in self.levels.items() if 'joint_controller' in name)


def _tracks_then(test_node, watch, seconds=3.0):
    """Let the graph run, and check that the leg is driven, not damped, over the last
    second once this node hears the states of one; or that the plant or the controller say
    why not (a host too slow for four real-time processes: a 1-CPU container without
    real-time rights keeps the leg safe through their timeouts, as it must)."""
    watch.spin(seconds)
    p = config()['plant_simulator']
    # (judged rows: a loaded host's irregular cycles leave fewer than it heard)
    since = time.time() - 1.0
    watch.spin_until(lambda: watch.judged_after(p, since) > 100)
    _t, safe = watch.safe_rows(p, since)
    assert safe.size > 100, safe.size
    _driven_or_says_why(watch, safe)
    return p


def _driven_or_says_why(watch, safe):
    """The rows were mostly driven, or the plant counted the timeouts that kept the leg safe,
    or the controller's status is not OK."""
    if safe.mean() < 0.5:
        return
    watch.spin_until(lambda: 'plant_simulator' in str(watch.levels), 10)
    plant = watch.plant()[2]
    said = sum(int(plant.get(k, 0)) for k in ('command_timeouts', 'liveness_timeouts'))
    assert said > 0 or watch.controller()[0] > 0, (safe.mean(), plant)


@pytest.mark.parametrize('stop', ['kill -9', 'SIGSTOP'])
def test_a_dead_or_stopped_joint_controller_behind_the_effort_controller_ends_in_the_safe_torque(
        tmp_path, ros_env, processes, test_node, stop):
    watch = Watch(test_node)           # matched while the graph starts
    graph = start_graph(tmp_path, ros_env, processes, test_node)
    p = _tracks_then(test_node, watch)
    stopped = time.time()
    os.kill(graph['controller'].pid, signal.SIGKILL if stop == 'kill -9' else signal.SIGSTOP)
    watch.spin(1.5)
    watch.spin_until(lambda: watch.judged_after(p, stopped) > 800)
    t, safe = watch.safe_rows(p, stopped)
    # the held command drives on at first, then the safe torque holds to the end
    assert safe.size > 500 and safe[-500:].all(), safe[-500:].mean()
    first = t[np.flatnonzero(safe)[0]]
    print(f'{stop}: the safe torque {1e3 * (first - stopped):.0f} ms after it')
    level, message, values = watch.plant()
    # the leg went safe by the liveness: its commands never stopped arriving (a slow host's
    # stalls may have timed some out before, which the liveness does not depend on)
    assert int(values['liveness_timeouts']) >= 1, values
    assert "the controller's liveness" in message, message
    if stop == 'SIGSTOP':
        os.kill(graph['controller'].pid, signal.SIGCONT)
        resumed = time.time()
        watch.spin(3.0)
        watch.spin_until(lambda: watch.judged_after(p, resumed + 1.5) > 600)
        _t, safe = watch.safe_rows(p, resumed + 1.5)
        assert safe.size > 500, safe.size
        _driven_or_says_why(watch, safe)                               # driven again


def test_a_frozen_driver_behind_the_broadcaster_is_seen_and_answered_with_the_safe_torque(
        tmp_path, ros_env, processes, test_node):
    watch = Watch(test_node)
    graph = start_graph(tmp_path, ros_env, processes, test_node)
    _tracks_then(test_node, watch)
    c = config()['joint_controller']
    frozen = time.monotonic()
    # the leg's process stops: the hardware interface keeps its last state, and the
    # broadcaster publishes it with fresh stamps
    os.kill(graph['plant'].pid, signal.SIGSTOP)
    try:
        watch.spin(2.5)
        watch.spin_until(lambda: int(watch.controller()[2].get('driver_frozen_states', 0)) > 500
                         and sum(1 for when, _tau in watch.commands if when > frozen + 0.5)
                         > 500)
    finally:
        os.kill(graph['plant'].pid, signal.SIGCONT)
    level, message, values = watch.controller()
    assert level == 2 and int(values['driver_frozen_states']) > 500, (level, message)
    # named, unless a slow host's following-error fault (an ERROR too) came first
    assert "the driver's measurements lost" in message or 'following' in message, message
    # and what it sends: the damping law at the frozen velocity, the same every cycle
    late = [tau for when, tau in watch.commands if when > frozen + 0.5]
    assert len(late) > 500
    held_qd = watch.rows[-1][1]
    np.testing.assert_allclose(late[-1], damping_torque(held_qd, c['safe_damping'],
                                                        c['effort_limit']), atol=1e-9)
