"""A controller_manager in a process of its own, as ros2_control_node runs one (ros-controls/
ros2_control, controller_manager/src/ros2_control_node.cpp: read, update, write at
update_rate), with the stand-ins of stand_in_ros2_control.py: topic-based hardware
(TopicBasedSystem) between it and the simulated leg, joint_state_broadcaster and
effort_controller, a JointGroupEffortController. So the joint controller's commands reach the
leg as on a ros2_control host: /effort_controller/commands -> effort_controller (held) ->
/exo/joint_commands (every cycle with threshold -1) -> plant_simulator, and the leg's states
come back as joint_state_broadcaster publishes them: stamped with the update time, the
joints by name, from the hardware's last state (held when the leg stops publishing).

Usage: python stand_in_controller_manager.py PARAMS_YAML [--threshold T]
"""
import argparse
import sys
import time

from stand_in_ros2_control import ControllerManager
from stand_in_ros2_control import JointGroupEffortController
from stand_in_ros2_control import JointStateBroadcaster
from stand_in_ros2_control import TopicBasedSystem

# the leg's own states, remapped away from /joint_states (plant_simulator -r), and the
# ros2_control_node.cpp's kSchedPriority: the cm thread's SCHED_FIFO priority by default
THREAD_PRIORITY = 50
# topic-based hardware's parameters of docs/hardware.md
PLANT_STATES = '/exo/plant/joint_states'
JOINT_COMMANDS = '/exo/joint_commands'


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('params')
    parser.add_argument('--threshold', type=float, default=-1.0,
                        help='trigger_joint_command_threshold')
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.qos import qos_profile_system_default
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.core.params import load_config
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io import cdr_fixed
    from exo_rmrctc.io import topics
    from exo_rmrctc.ros.scheduling import DeadlineLoop

    config = load_config(args.params)
    joints = list(config['/**']['joints'])
    rclpy.init()
    node = Node('controller_manager')
    hardware = TopicBasedSystem(joints, threshold=args.threshold)
    broadcaster = JointStateBroadcaster(urdf_joints=joints)
    effort = JointGroupEffortController(joints)
    manager = ControllerManager(hardware, {'joint_state_broadcaster': broadcaster,
                                           'effort_controller': effort})
    manager.activate()

    def on_plant_state(data):
        _stamp, names, q, qd, tau = cdr.decode_joint_state(data)
        hardware.on_joint_state(names, q, qd, tau)

    def on_command(data):
        effort.on_message(cdr.decode_float64_multi_array(data)[2])

    # TopicBasedSystem::on_init's QoS: states SensorDataQoS, commands QoS(1)
    node.create_subscription(JointState, PLANT_STATES, on_plant_state, qos_profile_sensor_data,
                             raw=True)
    commands_out = node.create_publisher(JointState, JOINT_COMMANDS,
                                         QoSProfile(depth=TopicBasedSystem.COMMAND_DEPTH))
    # ForwardControllersBase::on_configure and JointStateBroadcaster::on_configure:
    # rclcpp::SystemDefaultsQoS()
    node.create_subscription(Float64MultiArray, topics.COMMANDS, on_command,
                             qos_profile_system_default, raw=True)
    states_out = node.create_publisher(JointState, topics.JOINT_STATES,
                                       qos_profile_system_default)
    command_codec = topics.joint_command_codec(joints)
    state_codec = None

    def cycle(_k):
        nonlocal state_codec
        now_ns = time.time_ns()              # the update time, stamped on every state
        hardware.read()
        stamp, frame_id, names, position, velocity, effort_ = broadcaster.joint_state(
            now_ns, hardware.interfaces)
        if state_codec is None:
            state_codec = cdr_fixed.JointStateCodec(names, frame_id=frame_id)
        manager.update()
        if not rclpy.ok():
            return
        states_out.publish(state_codec.encode(stamp, position, velocity, effort_))
        sent = hardware.write(now_ns)
        if sent is not None:
            commands_out.publish(command_codec.encode(sent[0], sent[2], sent[1]))

    # controller_manager/src/ros2_control_node.cpp, main()'s cm_thread: read, update, write
    # at update_rate under SCHED_FIFO `thread_priority` (default kSchedPriority, 50), and a
    # late cycle skips the periods it missed (overruns.manage, true)
    loop = DeadlineLoop(config['/**']['base_period_s'], cycle, catch_up=False,
                        priority=THREAD_PRIORITY, name='cm cycles')
    loop.start()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        loop.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
