"""A real driver in the plant simulator's place, and a controller_manager's commands to the
simulated leg: the ros2_control contract as real processes (docs/hardware.md)."""
import pathlib
import signal
import subprocess
import sys
import time

from conftest import node_command
import numpy as np
import pytest
from stand_in_driver import OTHER_JOINTS
from stand_in_driver import published_names

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.io import cdr
from exo_rmrctc.io import topics
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import read_run

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
HERE = pathlib.Path(__file__).resolve().parent


@pytest.mark.flaky(reruns=2, reruns_delay=2)      # real time on a shared host (test_graph.py)
def test_run_with_a_driver_in_the_plants_place_connects_tracks_and_reports(tmp_path, ros_env,
                                                                            processes):
    # The driver publishes only /joint_states and /diagnostics, its states as
    # joint_state_broadcaster does (9 joints in its own order, frame_id base_link); `run
    # --remote plant_simulator` waits for nothing else, and the controller takes every state.
    params = tmp_path / 'params.yaml'
    config = load_config(packaged('realtime.yaml'),
                         {'/**': {'scenario': 'sequential', 'duration_s': 4.0}})
    params.write_text(config.to_yaml())
    processes([sys.executable, str(HERE / 'stand_in_driver.py'), str(params)], ros_env,
              tmp_path / 'driver.log')
    bag = tmp_path / 'run.mcap'
    run = subprocess.run(
        [sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--remote', 'plant_simulator',
         '--config', str(params), '--duration', '4', '--bag', str(bag), '--no-figures',
         '--domain-id', ros_env['ROS_DOMAIN_ID']],
        env=ros_env, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'the driver in its place runs on its own' in run.stdout
    assert 'joint_controller: ' in run.stdout and 'exo_driver: ' in run.stdout   # reported
    first = next(data for topic, *_rest, data in read_messages(bag, [topics.JOINT_STATES]))
    _stamp, frame_id, names, *_arrays = cdr.decode_joint_state(first, with_frame_id=True)
    assert frame_id == 'base_link' and names == published_names(config['/**']['joints'])
    assert not any(topic == topics.FRICTION for topic, *_ in read_messages(bag))
    result = read_run(bag)
    assert list(result.joint_names) == list(config['/**']['joints'])
    # Every state passes the contract's checks. Some arrive stale: at the connection (the
    # driver publishes while DDS matches its writer to the controller across processes, and
    # the reliable resend of those states arrives older than max_state_age_s), and after each
    # stall of a loaded host; the controller drops them as too old, as it must. How many
    # depends on the host, so only their kind is judged.
    controller = last_diagnostics(bag)['joint_controller']
    rejected = {k: int(v) for k, v in controller.items() if k.startswith('joint_states_rej')}
    stale = rejected.pop('joint_states_rejected_stamp_too_old', 0)
    assert rejected['joint_states_rejected'] == stale, rejected
    driver = last_diagnostics(bag)['exo_driver']
    moving = np.abs(result.qd).max(axis=1) > 0
    worst = np.degrees(np.nanmax(np.abs(result.error[moving])))
    # tracks, or says why not (the verdict of test_graph.py's real-time test)
    if int(controller['safe_mode_entries']) == 0 and int(driver['command_timeouts']) == 0:
        assert worst < 1.0, (worst, controller, driver)
    else:
        assert int(driver['safe_mode_entries']) > 0 or int(controller['safe_mode_entries']) > 0


def _lockstep_plant(tmp_path, ros_env, processes, test_node, command, steps):
    """The plant simulator in lockstep, answered by this node with `command(q, qd)` sent
    through `send`; returns the positions of the states it published."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from exo_rmrctc.ros.qos import qos_profile
    params = tmp_path / 'params.yaml'
    params.write_text(load_config(overrides={'/**': {'lockstep': True}}).to_yaml())
    plant = processes(node_command('plant_simulator', '--params-file', str(params)), ros_env,
                      tmp_path / f'plant_{command.__name__}.log')
    states = []
    codec = topics.joint_state_codec(load_config()['/**']['joints'])

    def on_state(data):
        _stamp, _names, q, qd, _effort = codec.decode(data)
        states.append(np.array(q))
        if len(states) <= steps:
            command(np.array(q), np.array(qd))

    sub = test_node.create_subscription(JointState, topics.JOINT_STATES, on_state,
                                        qos_profile(topics.JOINT_STATES), raw=True)
    start = test_node.create_client(Trigger, '/plant_simulator/start')
    assert start.wait_for_service(timeout_sec=60)
    command.ready()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not command.matched():
        rclpy.spin_once(test_node, timeout_sec=0.05)
    future = start.call_async(Trigger.Request())
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(states) <= steps:
        rclpy.spin_once(test_node, timeout_sec=0.05)
    test_node.destroy_subscription(sub)
    plant.send_signal(signal.SIGINT)           # before the next plant: one at a time
    plant.wait(10)
    assert future.done() and len(states) > steps
    return np.array(states[:steps + 1])


class _Sender:
    """Answers each state with a PD hold of the first pose plus the model's gravity, through
    one of the plant's two command inputs."""

    def __init__(self, node, joint_state):
        self.node, self.joint_state = node, joint_state
        self.__name__ = 'joint_state' if joint_state else 'array'
        config = load_config()
        self.leg = list(config['/**']['joints'])
        self.setup = build_setup(config)
        self.hold = self.setup.trajectory.sample_at(0.0)[0] + 0.05
        self.pub = None

    def ready(self):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from exo_rmrctc.ros.qos import qos_profile
        if self.joint_state:
            self.codec = topics.joint_command_codec(self.leg)
            # a hardware interface commands every joint it has, in its own order
            self.names = published_names(self.leg)
            self.where = [self.names.index(j) for j in self.leg]
            self.pub = self.node.create_publisher(JointState, topics.JOINT_COMMANDS,
                                                  qos_profile(topics.JOINT_COMMANDS))
        else:
            self.codec = topics.by_name(topics.COMMANDS).codec(len(self.leg))
            self.pub = self.node.create_publisher(Float64MultiArray, topics.COMMANDS,
                                                  qos_profile(topics.COMMANDS))

    def matched(self):
        return self.pub.get_subscription_count() >= 1

    def __call__(self, q, qd):
        tau = (self.setup.model.gravity(q) + 200.0 * (self.hold - q) - 10.0 * qd)
        if self.joint_state:
            effort = np.zeros(len(self.names))
            effort[self.where] = tau
            effort[self.names.index(OTHER_JOINTS[1])] = 3.0      # not the leg's: ignored
            self.pub.publish(self.codec.encode(0, effort, self.names))
        else:
            self.pub.publish(self.codec.encode(tau))


def test_the_plant_driven_by_joint_state_commands_moves_as_with_arrays(tmp_path, ros_env,
                                                                       processes, test_node):
    # Lockstep: each command steps the plant once, so the same torques through either input
    # give the same states, to the last bit; the hold pose is reached (the leg is driven).
    steps = 300
    runs = {}
    for joint_state in (False, True):
        sender = _Sender(test_node, joint_state)
        runs[sender.__name__] = _lockstep_plant(tmp_path, ros_env, processes, test_node,
                                                sender, steps)
        test_node.destroy_publisher(sender.pub)
    np.testing.assert_array_equal(runs['joint_state'], runs['array'])
    moved = np.abs(runs['array'][-1] - runs['array'][0])
    assert np.all(moved > 0.02), moved                      # towards the hold, 0.05 rad away


def test_start_starts_the_trajectory_of_nodes_started_by_hand_beside_a_driver(tmp_path, ros_env,
                                                                             processes):
    # A driver in the plant's place has no ~/start: `exo-rmrctc start` tells it from a plant
    # still being built by the driver's /joint_states, and starts the trajectory alone.
    params = tmp_path / 'params.yaml'
    params.write_text(load_config(packaged('realtime.yaml'),
                                  {'/**': {'scenario': 'sequential'}}).to_yaml())
    processes([sys.executable, str(HERE / 'stand_in_driver.py'), str(params)], ros_env,
              tmp_path / 'driver.log')
    processes([sys.executable, '-m', 'exo_rmrctc.nodes.container', 'trajectory_publisher',
               'model_node', 'joint_controller', '--ros-args', '--params-file', str(params)],
              ros_env, tmp_path / 'container.log')
    done = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'start', '--wait', '60'],
                          env=ros_env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert done.stdout.splitlines() == [
        'no /plant_simulator/start: the driver publishing /joint_states runs on its own',
        '/trajectory_publisher/start: started'], done.stdout
