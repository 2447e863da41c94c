"""The nodes' shared machinery: the warning throttle, the input thread, a container's start-up
SIGINT, the player's restamping."""
import time

import numpy as np
import pytest

from exo_rmrctc.io import node_table
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.ros.diagnostics import WarningThrottle
from exo_rmrctc.ros.qos import qos_profile

QOS = qos_profile(JOINT_STATES)


def test_warning_throttle_prints_each_key_once_per_period(monkeypatch):
    printed = []

    class Node:
        def get_logger(self):
            return type('L', (), {'warning': lambda _self, text: printed.append(text)})()
    clock = [100.0]
    monkeypatch.setattr(time, 'monotonic', lambda: clock[0])
    w = WarningThrottle(Node(), period_s=1.0)
    for _ in range(50):
        w.warning('a', 'a bad')
        w.warning('b', 'b bad')
    assert printed == ['a bad', 'b bad']
    clock[0] += 1.0
    w.warning('a', 'a again')
    assert printed[-1] == 'a again' and len(printed) == 3


def test_a_sigint_that_start_up_drops_is_raised_once_the_nodes_are_built():
    import os
    import signal

    from exo_rmrctc.ros.run import StartupInterrupts
    before = signal.getsignal(signal.SIGINT)
    interrupts = StartupInterrupts()
    try:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)               # the handler raises at the next bytecode
            raise AssertionError('no KeyboardInterrupt')
        except KeyboardInterrupt:
            pass                          # what the compiler's ctypes callbacks do with it
        with pytest.raises(KeyboardInterrupt):
            interrupts.started()
        # once started, a SIGINT is a KeyboardInterrupt as by default, and nothing is kept
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        interrupts.started()
    finally:
        interrupts.restore()
    assert signal.getsignal(signal.SIGINT) is before


def test_input_thread_delivers_in_order_survives_a_failing_callback_and_stops(ros_env):
    import rclpy
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray
    from std_msgs.msg import String

    from exo_rmrctc.io import cdr
    from exo_rmrctc.ros.input_thread import InputThread
    rclpy.init()
    try:
        sender = rclpy.create_node('input_thread_sender')
        receiver = rclpy.create_node('input_thread_receiver')
        got, strings = [], []

        def on_array(data):              # serialized bytes
            value = cdr.decode_float64_multi_array(data)[2][0]
            if value == 3.0:
                raise RuntimeError('a callback that fails once')
            got.append(value)
        inputs = InputThread(receiver)
        inputs.add(Float64MultiArray, '/input_thread/array', on_array, QOS)
        inputs.add(String, '/input_thread/string', lambda data: strings.append(
            deserialize_message(data, String).data), QOS)
        inputs.start()
        # it is the receiver's own subscription (the graph shows the node), and no executor
        # sees it: the node's subscription list stays empty
        assert list(receiver.subscriptions) == []
        pubs = (sender.create_publisher(Float64MultiArray, '/input_thread/array', QOS),
                sender.create_publisher(String, '/input_thread/string', QOS))
        end = time.monotonic() + 10
        while time.monotonic() < end and not (
                pubs[0].get_subscription_count() and pubs[1].get_subscription_count()):
            time.sleep(0.05)
        names = [n for n, _ns in sender.get_node_names_and_namespaces()]
        assert 'input_thread_receiver' in names
        subscribers = sender.get_subscriptions_info_by_topic('/input_thread/array')
        assert [s.node_name for s in subscribers] == ['input_thread_receiver']
        for i in range(200):
            pubs[0].publish(Float64MultiArray(data=[float(i)]))
            if i % 20 == 0:
                pubs[1].publish(String(data=str(i)))
        end = time.monotonic() + 10
        while time.monotonic() < end and (len(got) < 199 or len(strings) < 10):
            time.sleep(0.01)
        assert got == [float(i) for i in range(200) if i != 3]
        assert strings == [str(i) for i in range(0, 200, 20)]
        assert inputs.failures == 1
        # the failure reaches the node's status once, named, then it is OK again
        status = inputs.health()
        assert status.level == 1 and 'RuntimeError: a callback that fails once' in \
            status.message, status
        assert inputs.health().level == 0, 'reported twice'
        inputs.close()
        assert not inputs._thread.is_alive()
        with pytest.raises(RuntimeError):
            inputs.add(String, '/input_thread/late', lambda m: None, QOS)
    finally:
        rclpy.try_shutdown()


# the thread's death is what the test makes
@pytest.mark.filterwarnings('ignore::pytest.PytestUnhandledThreadExceptionWarning')
def test_an_input_thread_that_fails_or_dies_says_so_in_its_nodes_status(ros_env):
    import rclpy

    from exo_rmrctc.core.safety.health import ERROR
    from exo_rmrctc.core.safety.health import OK
    from exo_rmrctc.core.safety.health import WARN
    from exo_rmrctc.ros.input_thread import InputThread
    from exo_rmrctc.ros.input_thread import threads_of
    rclpy.init()
    try:
        node = rclpy.create_node('input_thread_health')
        rounds = []

        def after_round():
            rounds.append(1)
            if len(rounds) == 3:
                raise ValueError('a round that fails')
            if len(rounds) == 6:
                raise SystemExit('what no thread survives')
        inputs = InputThread(node, after_round=after_round)
        assert threads_of(node) == [inputs] and inputs.health().level == OK
        inputs.start()
        end = time.monotonic() + 30
        while time.monotonic() < end and inputs._thread.is_alive():
            time.sleep(0.01)
        status = inputs.health()
        assert status.level == ERROR and 'stopped (ValueError: a round that fails)' in \
            status.message, status
        # its errors, had it lived: a WARN once, naming the last
        inputs._thread = type('Alive', (), {'ident': 1, 'is_alive': lambda self: True})()
        status = inputs.health()
        assert status.level == WARN and '1 input errors since the last report (ValueError' in \
            status.message, status
        assert inputs.health().level == OK
    finally:
        rclpy.try_shutdown()


def test_a_lagging_input_thread_hands_its_queued_messages_over_at_a_close_after_shutdown(
        ros_env):
    # The recorder's case at a clean stop: its batching thread is asleep while the publishers
    # send their last messages, then SIGINT shuts the context down before it closes.
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.io import cdr
    from exo_rmrctc.ros.input_thread import InputThread
    rclpy.init()
    try:
        sender = rclpy.create_node('input_thread_sender')
        receiver = rclpy.create_node('input_thread_receiver')
        got = []
        rounds = []
        inputs = InputThread(receiver, batch_s=60.0, after_round=lambda: rounds.append(1))
        inputs.add(Float64MultiArray, '/input_thread/array',
                   lambda data: got.append(cdr.decode_float64_multi_array(data)[2][0]), QOS)
        inputs.start()
        pub = sender.create_publisher(Float64MultiArray, '/input_thread/array', QOS)
        end = time.monotonic() + 10
        while time.monotonic() < end and not (pub.get_subscription_count() and rounds):
            time.sleep(0.05)
        assert rounds and pub.get_subscription_count() == 1
        for i in range(300):                     # QOS keeps 1000: none is overwritten
            pub.publish(Float64MultiArray(data=[float(i)]))
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        assert got == [] and len(rounds) == 1    # the thread sleeps through them
        rclpy.shutdown()
        inputs.close(drain=True)
        assert got == [float(i) for i in range(300)]
    finally:
        rclpy.try_shutdown()


def test_the_player_restamps_states_and_transforms_and_keeps_everything_else():
    from exo_rmrctc.io import cdr
    from exo_rmrctc.nodes.player import restamped
    data = cdr.encode_joint_state(5_000, ['a', 'b'], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0],
                                  frame_id='base_link')
    stamp, frame_id, names, pos, vel, eff = cdr.decode_joint_state(
        restamped(cdr.JOINT_STATE, data, 1_000), with_frame_id=True)
    assert (stamp, frame_id, names) == (6_000, 'base_link', ['a', 'b'])
    assert list(pos) + list(vel) + list(eff) == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    transforms = [(5_000, 'pelvis', 'thigh', np.array([1.0, 2.0, 3.0]),
                   np.array([0.0, 0.0, 0.0, 1.0]))]
    back = cdr.decode_tf_message(restamped(cdr.TF_MESSAGE, cdr.encode_tf_message(transforms),
                                           1_000))
    assert [(b[0], b[1], b[2]) for b in back] == [(6_000, 'pelvis', 'thigh')]
    assert list(back[0][3]) == [1.0, 2.0, 3.0] and list(back[0][4]) == [0.0, 0.0, 0.0, 1.0]


_CONTAINER_WITH_A_CRASH = """
import sys, time
from rclpy.node import Node
from exo_rmrctc.io import node_table
from exo_rmrctc.ros.run import run_nodes

class Faulty(Node):
    SPEC = node_table.node('model_node')
    def __init__(self):
        super().__init__(self.SPEC.name)
        self.create_timer(0.3, self.boom)
    def boom(self):
        raise RuntimeError('boom')

class Healthy(Node):
    SPEC = node_table.node('trajectory_publisher')
    def __init__(self):
        super().__init__(self.SPEC.name)
        self.ticks = 0
        self.create_timer(0.05, self.tick)
    def tick(self):
        self.ticks += 1
        print(f'tick {time.monotonic():.3f}', flush=True)

sys.exit(run_nodes([Faulty, Healthy], bus=False))
"""


def test_a_node_that_crashes_in_a_container_leaves_the_others_running(ros_env, tmp_path):
    import os
    import signal
    import subprocess
    import sys
    script = tmp_path / 'container.py'
    script.write_text(_CONTAINER_WITH_A_CRASH)
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=ros_env,
                         start_new_session=True)
    try:
        time.sleep(4.0)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)
    crash = [line for line in err.splitlines() if 'crashed' in line]
    assert crash == ['error: node model_node crashed (RuntimeError: boom); the other nodes of '
                     'this process run on'], err
    assert 'Traceback' not in err, err
    ticks = [float(line.split()[1]) for line in out.splitlines() if line.startswith('tick')]
    # the healthy node ticked on for seconds after the crash (at 0.3 s of its start)
    assert len(ticks) > 40 and ticks[-1] - ticks[0] > 2.5, out
    assert p.returncode == 1


@pytest.mark.parametrize('name', [spec.name for spec in node_table.GRAPH + node_table.TOOLS])
def test_each_node_executable_prints_its_help_without_starting(name, capsys, monkeypatch):
    import importlib

    import rclpy
    monkeypatch.setattr(rclpy, 'init', lambda **_: pytest.fail('a node started'))
    main = importlib.import_module(node_table.node(name).module).main
    assert main([name, '--help']) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'usage: {name} [--ros-args') and f'\n{name}: ' in out, out
    # --help after --ros-args is rclpy's to read, not ours
    from exo_rmrctc.ros.run import node_help
    assert node_help([node_table.node(name)], ['--ros-args', '--help']) is None
