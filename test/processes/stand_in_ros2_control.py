"""Stand-ins for the ros2_control pieces a controller_manager puts between the joint controller
and the leg, written from the upstream sources (jazzy branches), with no ROS: the process
stand_in_controller_manager.py runs them at 1 kHz, and test_ros2_control_stand_ins.py checks
each against the behaviour of the source it follows, the inconvenient parts included.

Interfaces are a dict {'<prefix>/<interface>': float}, as the resource manager's handles are
named (hardware_interface/src/resource_manager.cpp). Each class cites the file and the
function it follows.
"""
import math

NAN = float('nan')


class ForwardCommandController:
    """ros-controls/ros2_controllers, forward_command_controller/src/
    forward_controllers_base.cpp (ForwardControllersBase) and forward_command_controller.cpp
    (read_parameters: one command interface `<joint>/<interface_name>` per joint).

    - on_configure's subscription callback: a message with any non-finite value is dropped
      ("Non-finite value received. Dropping message"); any other is kept as the newest;
    - update(): takes the newest message if one came; an all-NaN buffer (the state after
      on_activate and on_deactivate: reset_controller_reference_msg) writes nothing and
      returns OK; a size other than the interfaces' returns ERROR (which makes the
      controller_manager deactivate it); otherwise writes the values, and keeps writing
      the same ones at every cycle until another message comes: it holds the last command
      for ever.
    """

    def __init__(self, joints, interface_name):
        self.command_interfaces = [f'{joint}/{interface_name}' for joint in joints]
        self.active = False
        self._newest = None
        self._commands = [NAN] * len(self.command_interfaces)
        self.dropped = 0

    def on_message(self, data):
        """The ~/commands subscription (std_msgs/Float64MultiArray data)."""
        data = list(data)
        if not all(math.isfinite(v) for v in data):
            self.dropped += 1
            return
        self._newest = data

    def on_activate(self):
        self._commands = [NAN] * len(self.command_interfaces)
        self._newest = None
        self.active = True

    def on_deactivate(self, interfaces):
        self._commands = [NAN] * len(self.command_interfaces)
        self._newest = None
        self.active = False

    def update(self, interfaces):
        """One cycle; 'OK' or 'ERROR'."""
        if self._newest is not None:
            self._commands, self._newest = self._newest, None
        if all(math.isnan(v) for v in self._commands):
            return 'OK'                                    # no command received yet
        if len(self._commands) != len(self.command_interfaces):
            return 'ERROR'
        for name, value in zip(self.command_interfaces, self._commands):
            interfaces[name] = value
        return 'OK'


class JointGroupEffortController(ForwardCommandController):
    """ros-controls/ros2_controllers, effort_controllers/src/joint_group_effort_controller.cpp:
    a ForwardCommandController whose interface_name is `effort`, and whose on_deactivate
    also sets every command interface to 0.0 ("stop all joints"): the zero torque, not a
    safe torque of any kind."""

    def __init__(self, joints):
        super().__init__(joints, 'effort')

    def on_deactivate(self, interfaces):
        super().on_deactivate(interfaces)
        for name in self.command_interfaces:
            interfaces[name] = 0.0


class JointStateBroadcaster:
    """ros-controls/ros2_controllers, joint_state_broadcaster/src/joint_state_broadcaster.cpp
    with its default parameters (joint_state_broadcaster_parameters.yaml: no joints or
    interfaces, so every state interface; use_urdf_to_filter true; publish_dynamic_joint_states
    true) unless given:

    - init_joint_data(): the names that have a position, velocity or effort interface
      (after map_interface_to_joint_state); with a URDF and use_urdf_to_filter, only the
      URDF's non-fixed joints, in the order of urdf::Model::joints_, a std::map: by name;
      then extra_joints, whose values are 0.0;
    - init_joint_state_msg(): an interface a joint lacks is NaN (kUninitializedValue);
    - update(time, period): header.stamp = time, the controller_manager's update time, not
      the measurement's; the values are the interfaces' at this cycle, whatever their age;
    - /dynamic_joint_states: every name with every interface, GPIOs included
      (init_dynamic_joint_state_msg; control_msgs/DynamicJointState, which these wheels do
      not carry: dynamic_joint_state() gives its content, the process cannot publish it);
    - both publishers have rclcpp::SystemDefaultsQoS() (on_configure); with
      use_local_topics under ~/ (`/<name>/joint_states`).
    """

    def __init__(self, urdf_joints=None, joints=(), interfaces=(), extra_joints=(),
                 map_interface_to_joint_state=None, frame_id='base_link'):
        self.urdf_joints = None if urdf_joints is None else set(urdf_joints)
        self.joints, self.interfaces = list(joints), list(interfaces)
        self.extra_joints = list(extra_joints)
        mapping = {'position': 'position', 'velocity': 'velocity', 'effort': 'effort'}
        mapping.update(map_interface_to_joint_state or {})
        # get_map_interface_parameter: an interface asked for by name keeps it
        self.to_field = {(name if field not in self.interfaces else field): field
                         for field, name in mapping.items()}
        self.frame_id = frame_id
        self.names = None

    def state_interface_names(self, available):
        """state_interface_configuration(): ALL, or joints x interfaces."""
        if not self.joints or not self.interfaces:
            return list(available)
        return [f'{j}/{i}' for j in self.joints for i in self.interfaces]

    def _values(self, interfaces):
        values = {}
        for full in self.state_interface_names(interfaces):
            prefix, name = full.rsplit('/', 1)
            values.setdefault(prefix, {})[self.to_field.get(name, name)] = interfaces[full]
        return values

    def on_activate(self, interfaces):
        values = self._values(interfaces)
        names = [p for p, fields in values.items()
                 if any(f in fields for f in ('position', 'velocity', 'effort'))
                 and (self.joints or self.urdf_joints is None or p in self.urdf_joints)]
        if self.urdf_joints is not None and not self.joints:
            names = sorted(names)                   # the URDF model's std::map of joints
        self.names = names + [j for j in self.extra_joints if j not in values]

    def joint_state(self, time_ns, interfaces):
        """update(): (stamp_ns, frame_id, names, position, velocity, effort)."""
        values = self._values(interfaces)
        arrays = []
        for field in ('position', 'velocity', 'effort'):
            arrays.append([values[n].get(field, NAN) if n in values else 0.0
                           for n in self.names])
        return (time_ns, self.frame_id, list(self.names), *arrays)

    def dynamic_joint_state(self, time_ns, interfaces):
        """update()'s DynamicJointState: (stamp_ns, [(name, {interface: value})])."""
        values = self._values(interfaces)
        values.update({j: {'position': 0.0, 'velocity': 0.0, 'effort': 0.0}
                       for j in self.extra_joints if j not in values})
        return time_ns, sorted(values.items())


class TopicBasedSystem:
    """PickNikRobotics/topic_based_ros2_control, src/topic_based_system.cpp (TopicBasedSystem):

    - on_init: commands and states start at 0.0 (an interface's initial_value where given);
      the commands publisher has rclcpp::QoS(1) (reliable, volatile, keep last 1), the states
      subscription rclcpp::SensorDataQoS() (best effort, keep last 5); defaults
      joint_commands_topic /robot_joint_commands, joint_states_topic /robot_joint_states,
      trigger_joint_command_threshold 1e-5 (topic_based_system.hpp);
    - export_*_interfaces: the joints' position, velocity, acceleration and effort only
      (another interface throws); no GPIO is exported;
    - read(): the latest JointState received is copied in, by name: held when none comes;
    - write(): diff = sum |position state - position command| over the joints (the position
      interfaces only: with effort commands the position commands stay at their initial
      value); nothing is published when diff <= trigger_joint_command_threshold, so a
      threshold of 0 sends nothing while the leg sits at q = 0 and -1 sends every cycle;
      the message names every joint, stamped node_->now(), with each joint's effort command.
    """

    DEFAULT_THRESHOLD = 1e-5
    COMMAND_DEPTH = 1
    STATE_DEPTH = 5

    def __init__(self, joints, threshold=DEFAULT_THRESHOLD, initial_position=None):
        self.joints = list(joints)
        self.threshold = float(threshold)
        start = initial_position or {}
        self.interfaces = {}
        for j in self.joints:
            for i in ('position', 'velocity', 'effort'):
                self.interfaces[f'{j}/{i}'] = start.get(j, 0.0) if i == 'position' else 0.0
        self.commands = {f'{j}/effort': 0.0 for j in self.joints}
        self.position_commands = {j: start.get(j, 0.0) for j in self.joints}
        self.latest = None

    def on_joint_state(self, names, position, velocity, effort):
        self.latest = (list(names), list(position), list(velocity), list(effort))

    def read(self):
        if self.latest is None:
            return
        names, position, velocity, effort = self.latest
        for k, name in enumerate(names):
            if name in self.joints:
                self.interfaces[f'{name}/position'] = position[k]
                if velocity:
                    self.interfaces[f'{name}/velocity'] = velocity[k]
                if effort:
                    self.interfaces[f'{name}/effort'] = effort[k]

    def write(self, now_ns):
        """The JointState to publish, (stamp_ns, names, effort), or None."""
        diff = sum(abs(self.interfaces[f'{j}/position'] - self.position_commands[j])
                   for j in self.joints)
        if diff <= self.threshold:
            return None
        return now_ns, list(self.joints), [self.commands[f'{j}/effort'] for j in self.joints]


class ControllerManager:
    """ros-controls/ros2_control, controller_manager/src/controller_manager.cpp
    (ControllerManager::read, update, write, as ros2_control_node's loop calls them): each
    cycle reads the hardware, updates every active controller with the update time, and
    writes the hardware. A controller whose update() returns ERROR is deactivated at the end
    of that update ("Deactivating controllers ... as their update resulted in an error!"),
    and its on_deactivate runs; nothing activates it again. enforce_command_limits is
    false by default (controller_manager_parameters.yaml): no limits are applied here.
    Command interfaces are shared with the hardware: what a controller writes, the
    hardware's write() sends."""

    def __init__(self, hardware, controllers):
        self.hardware = hardware
        self.controllers = dict(controllers)
        self.interfaces = hardware.commands
        self.deactivated = []

    def activate(self):
        for controller in self.controllers.values():
            if isinstance(controller, JointStateBroadcaster):
                controller.on_activate(self.hardware.interfaces)
            else:
                controller.on_activate()
                controller.active = True

    def update(self):
        for name, controller in self.controllers.items():
            if isinstance(controller, JointStateBroadcaster) or not controller.active:
                continue
            if controller.update(self.interfaces) == 'ERROR':
                controller.on_deactivate(self.interfaces)
                self.deactivated.append(name)
