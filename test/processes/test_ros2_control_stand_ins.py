"""The ros2_control stand-ins (stand_in_ros2_control.py) hold the behaviours of the upstream
sources they cite, the inconvenient ones first; and the liveness of docs/hardware.md, carried
by a ForwardCommandController into a GPIO command interface, ends a dead controller's held
command in a driver's ActuatorGuard. No ROS: the classes' logic alone."""
import math

import numpy as np
import pytest
from stand_in_ros2_control import ControllerManager
from stand_in_ros2_control import ForwardCommandController
from stand_in_ros2_control import JointGroupEffortController
from stand_in_ros2_control import JointStateBroadcaster
from stand_in_ros2_control import TopicBasedSystem

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.safety.actuator_guard import ActuatorGuard
from exo_rmrctc.core.safety.supervisor import damping_torque

JOINTS = ['hip_flexion', 'knee_flexion']


def _manager(threshold=-1.0):
    hardware = TopicBasedSystem(JOINTS, threshold=threshold)
    effort = JointGroupEffortController(JOINTS)
    manager = ControllerManager(hardware, {'effort_controller': effort})
    manager.activate()
    return manager, hardware, effort


def test_the_effort_controller_holds_its_last_command_for_ever():
    manager, hardware, effort = _manager()
    manager.update()                              # no command yet: nothing written
    assert hardware.commands == {'hip_flexion/effort': 0.0, 'knee_flexion/effort': 0.0}
    effort.on_message([3.0, -2.0])
    for _ in range(10000):                        # ten seconds of cycles, no new message
        manager.update()
        assert hardware.commands == {'hip_flexion/effort': 3.0, 'knee_flexion/effort': -2.0}


def test_a_non_finite_command_is_dropped_and_a_wrong_size_one_deactivates_to_zero_torque():
    manager, hardware, effort = _manager()
    effort.on_message([3.0, -2.0])
    manager.update()
    effort.on_message([math.nan, math.nan])        # dropped in the subscription callback
    effort.on_message([1.0, math.inf])
    manager.update()
    assert effort.dropped == 2 and hardware.commands['hip_flexion/effort'] == 3.0
    effort.on_message([1.0, 2.0, 3.0])
    manager.update()                               # ERROR: the manager deactivates it
    assert manager.deactivated == ['effort_controller'] and not effort.active
    assert hardware.commands == {'hip_flexion/effort': 0.0, 'knee_flexion/effort': 0.0}
    effort.on_message([5.0, 5.0])
    manager.update()                               # inactive: nothing reaches the leg
    assert hardware.commands == {'hip_flexion/effort': 0.0, 'knee_flexion/effort': 0.0}


def test_topic_based_hardware_sends_nothing_at_q_0_with_threshold_0_and_always_with_minus_1():
    for threshold, sends_at_zero in ((0.0, False), (TopicBasedSystem.DEFAULT_THRESHOLD, False),
                                     (-1.0, True)):
        hardware = TopicBasedSystem(JOINTS, threshold=threshold)
        hardware.on_joint_state(JOINTS, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
        hardware.read()
        assert (hardware.write(1) is not None) == sends_at_zero, threshold
        hardware.on_joint_state(JOINTS, [0.1, 0.0], [0.0, 0.0], [0.0, 0.0])
        hardware.read()
        assert hardware.write(2) is not None, threshold   # the leg away from q = 0
    assert TopicBasedSystem.COMMAND_DEPTH == 1


def test_topic_based_hardware_keeps_its_last_state_when_the_leg_stops_publishing():
    hardware = TopicBasedSystem(JOINTS)
    hardware.on_joint_state(['knee_flexion', 'other', 'hip_flexion'], [0.2, 9.0, 0.1],
                            [1.0, 9.0, 2.0], [])
    for _ in range(100):
        hardware.read()
    assert hardware.interfaces == {'hip_flexion/position': 0.1, 'hip_flexion/velocity': 2.0,
                                   'hip_flexion/effort': 0.0, 'knee_flexion/position': 0.2,
                                   'knee_flexion/velocity': 1.0, 'knee_flexion/effort': 0.0}


def test_the_broadcaster_stamps_its_update_time_orders_by_name_and_fills_nan():
    interfaces = {'knee_flexion/position': 0.2, 'knee_flexion/velocity': 1.0,
                  'hip_flexion/position': 0.1,            # no velocity, no effort
                  'passive_toe/position': 0.0,            # not in the URDF
                  'exo_driver/measurements': 42.0}        # a GPIO state interface
    jsb = JointStateBroadcaster(urdf_joints=JOINTS, extra_joints=['right_knee'])
    jsb.on_activate(interfaces)
    stamp, frame, names, q, qd, tau = jsb.joint_state(1234, interfaces)
    assert stamp == 1234 and frame == 'base_link'
    assert names == ['hip_flexion', 'knee_flexion', 'right_knee']
    assert q == [0.1, 0.2, 0.0] and qd[1:] == [1.0, 0.0] and math.isnan(qd[0])
    assert math.isnan(tau[0]) and math.isnan(tau[1]) and tau[2] == 0.0
    # the same values again, a second later: a frozen driver's state, with a fresh stamp
    assert jsb.joint_state(1_000_001_234, interfaces)[2:] == (names, q, qd, tau)
    _stamp, dynamic = jsb.dynamic_joint_state(1234, interfaces)
    assert [name for name, _ in dynamic] == ['exo_driver', 'hip_flexion', 'knee_flexion',
                                             'passive_toe', 'right_knee']
    assert dict(dynamic)['exo_driver'] == {'measurements': 42.0}


def test_a_liveness_broadcaster_publishes_a_gpio_count_as_a_joint_position():
    # config/ros2_controllers.yaml's driver_liveness_broadcaster: joints [exo_driver],
    # interfaces [measurements], the interface mapped to position
    interfaces = {'exo_driver/measurements': 42.0, 'hip_flexion/position': 0.1}
    jsb = JointStateBroadcaster(urdf_joints=JOINTS, joints=['exo_driver'],
                                interfaces=['measurements'],
                                map_interface_to_joint_state={'position': 'measurements'})
    jsb.on_activate(interfaces)
    _stamp, _frame, names, q, qd, tau = jsb.joint_state(0, interfaces)
    assert names == ['exo_driver'] and q == [42.0]
    assert math.isnan(qd[0]) and math.isnan(tau[0])


def test_the_liveness_through_a_gpio_ends_a_dead_controllers_held_command_in_the_driver():
    # A driver's hardware interface as docs/hardware.md asks: effort_controller's command
    # goes through its ActuatorGuard, and at each write() the guard reads the liveness
    # controller's GPIO command interface. The joint controller dies: effort_controller
    # holds its torque and liveness_controller its count, at every cycle, for ever.
    p = load_config()['plant_simulator']
    guard = ActuatorGuard.from_params({**p, 'behind_controller_manager': True})
    joints = list(p['joints'])
    hardware = TopicBasedSystem(joints)
    hardware.commands['controller_liveness/count'] = math.nan
    effort = JointGroupEffortController(joints)
    liveness = ForwardCommandController(['controller_liveness'], 'count')
    manager = ControllerManager(hardware, {'effort_controller': effort,
                                           'liveness_controller': liveness})
    manager.activate()
    qd = np.full(7, 0.2)
    command = np.array([20.0, 30.0, 5.0, 10.0, 2.0, 3.0, 1.0])
    safe = damping_torque(qd, p['safe_damping'], p['effort_limit'])
    dt, died = 0.001, 1.0
    applied = []
    for k in range(2000):
        t = k * dt
        if t < died:
            effort.on_message(command)
            if k % 10 == 0:
                liveness.on_message([k / 10 + 1])
        manager.update()
        # the hardware interface's write(): a command read from its interfaces is "received"
        # now, every cycle; the liveness count tells whether anyone still sends it
        held = np.array([hardware.commands[f'{j}/effort'] for j in joints])
        guard.accept(held, None, t)
        guard.on_liveness(hardware.commands['controller_liveness/count'], t)
        applied.append(guard.torque(t, np.zeros(7), qd, held, dt).copy())
    applied = np.array(applied)
    times = np.arange(2000) * dt
    np.testing.assert_allclose(applied[(times > 0.5) & (times < died)], command[None, :].repeat(
        np.count_nonzero((times > 0.5) & (times < died)), axis=0))
    is_safe = np.all(np.isclose(applied, safe), axis=1)
    first = times[np.flatnonzero(is_safe & (times > died))[0]]
    timeout = p['command_timeout_s']
    assert died < first <= died + timeout + dt
    assert is_safe[times >= first].all()
    assert guard.safe_why == 'liveness timeout' and guard.diagnostics(2.0)['command_timeouts'] == 0


def test_without_the_liveness_the_same_driver_drives_the_leg_on_for_ever():
    # what docs/hardware.md's old remedy gave: an ActuatorGuard fed by each command
    # interface read never times out behind a JointGroupEffortController
    p = load_config()['plant_simulator']
    guard = ActuatorGuard.from_params(p)
    command = np.full(7, 5.0)
    for k in range(3000):
        guard.accept(command, None, k * 1e-3)
        tau = guard.torque(k * 1e-3, np.zeros(7), np.zeros(7), command, 1e-3)
    np.testing.assert_array_equal(tau, command)
    assert guard.diagnostics(3.0)['command_timeouts'] == 0


@pytest.mark.parametrize('value', [math.nan, 7.0])
def test_a_forward_controller_deactivated_leaves_nan_and_writes_nothing(value):
    hardware = TopicBasedSystem(JOINTS)
    hardware.commands['controller_liveness/count'] = value
    liveness = ForwardCommandController(['controller_liveness'], 'count')
    manager = ControllerManager(hardware, {'liveness_controller': liveness})
    manager.activate()
    manager.update()
    assert hardware.commands['controller_liveness/count'] is value or (
        math.isnan(value) and math.isnan(hardware.commands['controller_liveness/count']))
