"""The ros2_control contract: the URDF's <ros2_control> block and <dynamics>, and
config/ros2_controllers.yaml, against the message contract (io/topics.py) and the
configuration."""
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.urdf import MOCK_HARDWARE
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.io import topics

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module')
def setup():
    return build_setup(load_config(overrides={'plant_simulator': {'friction_scale': 1.5}}))


def test_the_ros2_control_block_declares_the_leg_as_the_configuration_has_it(setup):
    robot = ET.fromstring(plant_description(setup))
    (block,) = robot.findall('ros2_control')
    assert block.get('type') == 'system'
    assert block.find('hardware/plugin').text == MOCK_HARDWARE
    config = setup.config
    joints = block.findall('joint')
    assert [j.get('name') for j in joints] == list(config['/**']['joints'])
    for joint, limit in zip(joints, config['plant_simulator']['effort_limit']):
        (command,) = joint.findall('command_interface')
        assert command.get('name') == 'effort'
        bounds = {p.get('name'): float(p.text) for p in command.findall('param')}
        assert bounds == {'min': -limit, 'max': limit}
        assert [s.get('name') for s in joint.findall('state_interface')] == [
            'position', 'velocity', 'effort']


def test_each_joint_has_the_plants_friction_as_its_dynamics(setup):
    robot = ET.fromstring(plant_description(setup))
    dynamics = {j.get('name'): j.find('dynamics') for j in robot.findall('joint')
                if j.get('type') == 'revolute'}
    assert list(dynamics) == list(setup.config['/**']['joints'])
    np.testing.assert_allclose([float(d.get('damping')) for d in dynamics.values()],
                               setup.plant_friction.viscous, rtol=1e-11)
    np.testing.assert_allclose([float(d.get('friction')) for d in dynamics.values()],
                               setup.plant_friction.coulomb, rtol=1e-11)


def test_the_controllers_file_gives_the_graphs_topics_rate_and_joints():
    doc = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    config = load_config()
    manager = doc['controller_manager']['ros__parameters']
    rate = 1.0 / config['/**']['base_period_s']
    assert manager['update_rate'] == rate
    types = {name: manager[name]['type'] for name in ('joint_state_broadcaster',
                                                      'effort_controller')}
    assert types == {'joint_state_broadcaster': 'joint_state_broadcaster/JointStateBroadcaster',
                     'effort_controller': 'effort_controllers/JointGroupEffortController'}
    # the liveness both ways: the controller's count into the driver's GPIO command
    # interface, the driver's count of measurements out as a joint position
    assert manager['liveness_controller']['type'] == \
        'forward_command_controller/ForwardCommandController'
    assert '/liveness_controller/commands' == topics.LIVENESS
    assert doc['liveness_controller']['ros__parameters'] == {
        'joints': ['controller_liveness'], 'interface_name': 'count'}
    driver = doc['driver_liveness_broadcaster']['ros__parameters']
    assert manager['driver_liveness_broadcaster']['type'] == types['joint_state_broadcaster']
    assert driver['use_local_topics'] and driver['joints'] == [topics.DRIVER_NAME]
    assert driver['map_interface_to_joint_state'] == {'position': driver['interfaces'][0]}
    assert '/driver_liveness_broadcaster/joint_states' == topics.DRIVER_LIVENESS
    broadcaster = doc['joint_state_broadcaster']['ros__parameters']
    assert broadcaster['update_rate'] == rate
    assert broadcaster['frame_id'] == topics.STATE_FRAME
    # a JointGroupEffortController takes ~/commands, joint_state_broadcaster publishes
    # /joint_states (its node's namespace, the root here)
    (effort,) = [name for name, kind in types.items() if kind.endswith('EffortController')]
    assert f'/{effort}/commands' == topics.COMMANDS
    assert topics.JOINT_STATES == '/joint_states'
    assert doc['effort_controller']['ros__parameters']['joints'] == list(config['/**']['joints'])


def test_urdf_command_takes_the_hardware_plugin():
    out = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'urdf', '--hardware-plugin',
                          'topic_based_ros2_control/TopicBasedSystem'],
                         capture_output=True, text=True, check=True).stdout
    robot = ET.fromstring(out)
    assert robot.find('ros2_control/hardware/plugin').text == \
        'topic_based_ros2_control/TopicBasedSystem'
    assert all(j.find('dynamics') is not None for j in robot.findall('joint')
               if j.get('type') == 'revolute')


def _effort_limits(max_effort, lower, upper, q, qd):
    """ros-controls/ros2_control (jazzy), joint_limits/src/joint_limits_helpers.cpp,
    compute_effort_limits: at or beyond a position limit and moving on outwards (or at
    rest), the outward effort limit is 0."""
    low, high = -max_effort, max_effort
    if q <= lower and qd <= 0.0:
        low = 0.0
    elif q >= upper and qd >= 0.0:
        high = 0.0
    return low, high


def test_command_limits_stay_off_because_the_limiter_would_cut_the_knee_at_its_start_pose():
    # enforce_command_limits is set on purpose: the driver's ActuatorGuard applies the effort
    # limits and fades outward torque near the stops; ros2_control's limiter would zero any
    # positive knee torque at the standing pose, which is the knee's upper limit (0)
    doc = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    assert doc['controller_manager']['ros__parameters']['enforce_command_limits'] is False
    config = load_config()
    setup = build_setup(config)
    q0 = setup.trajectory.sample_at(0.0)[0]
    lower, upper = position_limits()
    cut = [name for j, name in enumerate(config['/**']['joints'])
           if 0.0 in _effort_limits(config['plant_simulator']['effort_limit'][j], lower[j],
                                    upper[j], q0[j], 0.0)]
    assert cut == ['knee_flexion'], cut
