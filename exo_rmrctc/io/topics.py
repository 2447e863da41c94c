"""The message contract of the node graph; the offline bags use the same table.

Each topic knows its type, rate, QoS and, for the Float64MultiArray topics, its fields: their
layout, units, acceptance bound and the RunResult field each fills when a bag is read back
(io/run_bag.py). ``Topic.codec(n)`` encodes and decodes them as named blocks (io/arrays.py).
Arrays are in the configured joint order (``/**: joints``); ``/joint_states`` carries names,
and consumers match by name. The stamped arrays put their time stamp (s, the publisher's
clock) in ``data[0]`` and declare ``layout.data_offset = 1``; ``layout.dim`` labels the
fields and the joint axis. Each topic names the nodes that publish it; SERVICES names the
services the nodes offer; io/node_table.py says which node takes and offers what, and renders the
README's topic table.
"""
from dataclasses import dataclass

from exo_rmrctc.core.control.modes import MODES
from exo_rmrctc.core.model.urdf import BASE_LINK
from exo_rmrctc.core.safety.checks import MAX_POSITION
from exo_rmrctc.core.safety.checks import MAX_VELOCITY
from exo_rmrctc.io import arrays
from exo_rmrctc.io import cdr_fixed
from exo_rmrctc.io.joint_commands import JointCommandCodec

__all__ = ['Field', 'Topic', 'TOPICS', 'RESULT_TOPICS', 'BAG_ONLY', 'by_name', 'Service',
           'SERVICES', 'service',
           'START', 'RESET_ESTOP', 'SET_MODE', 'JOINT_STATES', 'COMMANDS', 'JOINT_COMMANDS',
           'REFERENCE',
           'MODEL_STATE',
           'MODEL_RESTART', 'FRICTION', 'DIAGNOSTICS', 'ESTOP', 'HEARTBEAT', 'CLOCK',
           'ROBOT_DESCRIPTION',
           'TF', 'TF_STATIC', 'TF_RATE_HZ', 'LATCHED', 'STREAMS', 'DEPTH', 'DIAGNOSTICS_DEPTH',
           'RECORDER_DEPTH', 'EVERY_NODE', 'MAX_EFFORT', 'MAX_MODEL_STATE', 'MAX_REFERENCE',
           'depth', 'qos_yaml', 'offered_qos_yaml', 'STATE_FRAME', 'joint_state_codec',
           'joint_command_codec', 'LIVENESS', 'DRIVER_LIVENESS', 'DRIVER_NAME',
           'MAX_COUNT']

JOINT_STATES = '/joint_states'
# /joint_states' header.frame_id, as ros2_control's joint_state_broadcaster writes it (its
# frame_id parameter's default): the URDF's root
STATE_FRAME = BASE_LINK
MODEL_RESTART = '/exo/model_restart'
COMMANDS = '/effort_controller/commands'
# the same commands as a JointState (names, effort), as a topic-based ros2_control hardware
# interface sends them
JOINT_COMMANDS = '/exo/joint_commands'
# the joint controller's liveness, the count of the commands it sent: what tells a driver
# behind a JointGroupEffortController (which writes its last command at every cycle for ever)
# that the controller still runs. Named as the ForwardCommandController that forwards it into
# the driver's GPIO command interface (config/ros2_controllers.yaml, docs/hardware.md)
LIVENESS = '/liveness_controller/commands'
# the driver's liveness, the count of its measurements, as a joint_state_broadcaster with
# use_local_topics publishes a GPIO state interface (config/ros2_controllers.yaml): behind a
# controller_manager /joint_states carries the manager's update time, not the measurement's,
# and a frozen driver's last state again and again
DRIVER_LIVENESS = '/driver_liveness_broadcaster/joint_states'
DRIVER_NAME = 'exo_driver'       # its one entry's name (the GPIO's)
REFERENCE = '/exo/reference'
MODEL_STATE = '/exo/model_state'
FRICTION = '/exo/plant/friction_torque'
DIAGNOSTICS = '/diagnostics'
ESTOP = '/exo/estop'
# the operator device's heartbeat, watched by the plant / driver (heartbeat_timeout_s)
HEARTBEAT = '/exo/heartbeat'
CLOCK = '/clock'
ROBOT_DESCRIPTION = '/robot_description'
TF = '/tf'
TF_STATIC = '/tf_static'
# topics whose last message reaches late joiners (transient local, keep last 1)
LATCHED = (ESTOP, ROBOT_DESCRIPTION, TF_STATIC)
# the topics whose newest message is the one that counts, which the nodes take best effort
# (ros/qos.input_profile): the periodic ones, and the model restart request, sent again
# every core.loops.restart.RESTART_REPEAT_S until it is answered. The e-stop and the
# lockstep's /clock stay reliable; every topic is published reliable
STREAMS = (JOINT_STATES, COMMANDS, JOINT_COMMANDS, REFERENCE, MODEL_STATE, MODEL_RESTART,
           HEARTBEAT, LIVENESS, DRIVER_LIVENESS)
# /tf in the bags: one set of transforms per this many Hz of /joint_states stamps; a viewer
# needs no more, and 1 kHz would make them the largest topic of a bag
TF_RATE_HZ = 100.0
# Reliable, and deep enough to be lossless: a reliable writer still drops what a slow reader
# has not acknowledged once its keep-last history is full, and a recorder falls behind in
# bursts. 1000 samples is one second at 1 kHz. A reliable publisher also matches best-effort
# subscribers.
DEPTH = 1000
DIAGNOSTICS_DEPTH = 10
# The recorder's subscriptions, deeper than any writer: within one process a publisher hands
# its message straight into the recorder's history, so what bounds a stall of the recorder
# (a normal-priority thread beside the real-time loops) is this depth: 10 s at 1 kHz.
RECORDER_DEPTH = 10 * DEPTH

EVERY_NODE = '*'
# Acceptance bounds: what no input of this leg comes near, so a value beyond is garbage.
# N m: ten times the largest effort limit of the default actuators (kinematics.py)
MAX_EFFORT = 1500.0
# the model's state and torque are checked against one bound, the torque's
MAX_MODEL_STATE = MAX_EFFORT
# a reference is any finite value: the model node clamps its positions to the ranges of
# motion (and counts it), and the trajectory publisher refuses a trajectory beyond them
MAX_REFERENCE = 1e6
# a count in a double: exact up to 2^53, 285 000 years of 1 kHz
MAX_COUNT = 2.0 ** 53


@dataclass(frozen=True)
class Field:
    """One block of a stamped array: n values per row, one row per joint-axis vector (a
    matrix field has n rows). result: the RunResult field a bag's reader fills with it."""

    name: str
    unit: str
    bound: float
    rows: int = 1
    result: str = ''
    meaning: str = ''


@dataclass(frozen=True)
class Topic:
    """A topic of the contract. publishers: the nodes of the graph that publish it (EVERY_NODE
    for all of them; io/node_table.py knows the nodes); publisher_note: who else publishes it, or
    a remark on them. bus: serialized bytes that the nodes of a container
    hand each other over in-process (ros/local_bus.py). For a Float64MultiArray: fields and
    stamp (data[0], None for none); older: the field sets of earlier layouts, still read;
    sampled: how a bag's reader takes its value at a later row: 'motion' (moved with its
    velocity and acceleration, never across a gap in the stream) or 'held'."""

    name: str
    type: str
    publishers: tuple
    rate: str
    description: str
    units: str = ''
    qos: str = 'reliable, volatile, keep last 1000'
    publisher_note: str = ''
    bus: bool = True
    fields: tuple = ()
    stamp: str = None
    older: tuple = ()
    sampled: str = 'held'
    width: int = 0

    def codec(self, n):
        """The codec of this Float64MultiArray topic for n joints (io/arrays.py); a topic of
        fixed width (not one value per joint) takes that many values, whatever n."""
        if not self.fields:
            raise ValueError(f'{self.name} is not a Float64MultiArray of the contract')
        return (arrays.StampedCodec if self.stamp else arrays.PlainCodec)(self,
                                                                          self.width or n)

    def field(self, name):
        return next(f for f in self.fields if f.name == name)

    def fields_text(self):
        """The fields column of the README's table."""
        if not self.fields:
            return self.description
        rows = sum(f.rows for f in self.fields)
        names = ', '.join(f.name + (f' ({f.meaning})' if f.meaning else '')
                          + (f' ({f.rows} rows)' if f.rows > 1 else '') for f in self.fields)
        body = (f'{rows} x 7: {names}' if rows > 1 or self.stamp
                else f'data[{self.width or 7}]: {names}')
        text = f'data[0] {self.stamp}; then {body}' if self.stamp else body
        text += f' {self.description}' if self.description else ''
        bounds = sorted({f.bound for f in self.fields})
        return text + '; accepted within ' + ', '.join(f'{b:g}' for b in bounds)

    def units_text(self):
        if not self.fields:
            return self.units
        units = ', '.join(dict.fromkeys(f.unit for f in self.fields))
        return f's; {units}' if self.stamp else units


def _motion(position, velocity, acceleration, bound):
    return (Field('position', 'rad', bound, result=position),
            Field('velocity', 'rad/s', bound, result=velocity),
            Field('acceleration', 'rad/s^2', bound, result=acceleration))


PLANT, CONTROLLER, MODEL, TRAJECTORY = ('plant_simulator', 'joint_controller', 'model_node',
                                        'trajectory_publisher')
# the reference model's ticks (core/control/laws.py: mrctc and ctc tick every base period)
MODEL_RATE = 'model rate (100 Hz; base rate for mrctc, ctc)'
TOPICS = (
    Topic(JOINT_STATES, 'sensor_msgs/msg/JointState', (PLANT,), 'base rate (1 kHz)',
          'name, position, velocity, effort (torque applied over the period that ended at '
          f'the stamp); accepted within {MAX_POSITION:.4g} rad and {MAX_VELOCITY:g} rad/s',
          'rad, rad/s, N m', publisher_note='(or a real driver)',
          qos="reliable, volatile, keep last 1000; joint_state_broadcaster: the rmw's "
              'system default (rclcpp::SystemDefaultsQoS)'),
    Topic(COMMANDS, 'std_msgs/msg/Float64MultiArray', (CONTROLLER,), 'base rate (1 kHz)',
          '(JointGroupEffortController)',
          fields=(Field('effort', 'N m', MAX_EFFORT, result='tau_cmd',
                        meaning='torque command'),)),
    Topic(LIVENESS, 'std_msgs/msg/Float64MultiArray', (CONTROLLER,),
          'every liveness_ratio commands (100 Hz)', '(ForwardCommandController '
          'liveness_controller, into the GPIO command interface controller_liveness/count; a '
          'driver behind a JointGroupEffortController applies the safe torque when it has not '
          'changed for command_timeout_s)', width=1,
          fields=(Field('count', '-', MAX_COUNT, meaning='commands sent'),)),
    Topic(DRIVER_LIVENESS, 'sensor_msgs/msg/JointState', (PLANT,), 'model rate (100 Hz)',
          f'name [{DRIVER_NAME}], position: the count of its measurements (velocity, effort '
          'NaN); the joint controller with driver_liveness takes a count unchanged for '
          'state_timeout_s as stale states', '-',
          qos="reliable, volatile, keep last 1000; a broadcaster: the rmw's system default",
          publisher_note="(behind_controller_manager), or the driver's "
                         'driver_liveness_broadcaster'),
    Topic(JOINT_COMMANDS, 'sensor_msgs/msg/JointState', (), 'base rate (1 kHz)',
          'name and effort (position, velocity empty), joints selected by name; accepted '
          f'within {MAX_EFFORT:g}', 'N m', bus=False,
          qos='reliable, volatile, keep last 1 (TopicBasedSystem: rclcpp::QoS(1))',
          publisher_note='a topic-based ros2_control hardware interface (docs/hardware.md), '
                         'in place of /effort_controller/commands'),
    Topic(REFERENCE, 'std_msgs/msg/Float64MultiArray', (TRAJECTORY,), MODEL_RATE, '',
          stamp='t', sampled='motion',
          fields=_motion('q_ref', 'qd_ref', 'qdd_ref', MAX_REFERENCE)),
    Topic(MODEL_STATE, 'std_msgs/msg/Float64MultiArray', (MODEL,), MODEL_RATE,
          '(ctc: the reference itself, tau_M zero, no mass; the 4 x 7 layout without mass, of '
          'earlier bags, still reads)', stamp='tick time', sampled='motion',
          fields=_motion('q_model', 'qd_model', 'qdd_model', MAX_MODEL_STATE)[:2] + (
              Field('acceleration', 'rad/s^2', MAX_MODEL_STATE, result='qdd_model',
                    meaning='held until the next tick'),
              Field('effort', 'N m', MAX_MODEL_STATE, result='tau_model', meaning='tau_M'),
              Field('mass', 'kg m^2', MAX_MODEL_STATE, rows=7,
                    meaning="M_hat(q_M), the model's mass matrix, row by row")),
          older=(('position', 'velocity', 'acceleration', 'effort'),)),
    Topic(MODEL_RESTART, 'std_msgs/msg/Float64MultiArray', (CONTROLLER,),
          'on leaving a safe period of model_restart_after_s (0.5 s) or longer',
          '(the measured pose the reference model restarts from; it then rejoins the '
          'reference over rejoin_s)', stamp='t',
          fields=(Field('position', 'rad', MAX_VELOCITY), Field('velocity', 'rad/s',
                                                                 MAX_VELOCITY))),
    Topic(FRICTION, 'std_msgs/msg/Float64MultiArray', (PLANT,),
          '100 Hz (friction_ratio; offline bags: 1 kHz)', '(simulator only)', stamp='t',
          fields=(Field('friction', 'N m', MAX_EFFORT, result='tau_friction',
                        meaning='mean friction torque over the period from t'),)),
    Topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', (EVERY_NODE,), '1 Hz',
          'loop rate, period p50/p99/max, overruns, cycles missed, input ages, rejected and '
          'lost messages, mode', '-', qos='reliable, volatile, keep last 10', bus=False),
    Topic(ESTOP, 'std_msgs/msg/Bool', (), 'on change', 'data: true engages the e-stop '
          '(latched until ~/reset_estop on joint_controller and plant_simulator, with false '
          'published)', '-', qos='reliable, transient local, keep last 1', bus=False,
          publisher_note='the operator (a button, a supervisor, `exo-rmrctc estop`)'),
    Topic(HEARTBEAT, 'std_msgs/msg/Bool', (), "the device's (10 Hz from `exo-rmrctc estop "
          'heartbeat`)', 'data: true while the operator is there; false, or none for '
          'heartbeat_timeout_s, means the safe torque until it beats again and ~/reset_estop '
          'is called (plant_simulator; off by default)', '-', bus=False,
          publisher_note='the operator device (`exo-rmrctc estop heartbeat`)'),
    Topic(CLOCK, 'rosgraph_msgs/msg/Clock', (PLANT,),
          'every clock_ratio steps (100 Hz of sim time)', 'simulation time', 's',
          publisher_note='(lockstep mode only)'),
    Topic(ROBOT_DESCRIPTION, 'std_msgs/msg/String', (PLANT,), 'once, latched',
          "the plant's URDF (z-up, viewer geometry; docs/model.md)", 'm, kg',
          qos='reliable, transient local, keep last 1', bus=False,
          publisher_note='(as robot_state_publisher does)'),
)
# the stamped topics whose fields fill RunResult fields (io/run_bag.py, io/run_reader.py)
RESULT_TOPICS = tuple(t for t in TOPICS if t.stamp and any(f.result for f in t.fields))

# Written into every bag (by the recorder and the offline bag writer), not published: they
# are computed from /robot_description and /joint_states (io/tf.py), as robot_state_publisher
# would publish them on a live Jazzy host.
BAG_ONLY = (
    Topic(TF, 'tf2_msgs/msg/TFMessage', (), 'TF_RATE_HZ (100 Hz) of /joint_states stamps',
          'one transform per joint, parent -> child link', 'm, quaternion',
          qos='reliable, volatile, keep last 100', bus=False,
          publisher_note='bags only (recorder, offline runs)'),
    Topic(TF_STATIC, 'tf2_msgs/msg/TFMessage', (), 'once',
          'the fixed joints (base_link -> pelvis)', 'm, quaternion',
          qos='reliable, transient local, keep last 1', bus=False,
          publisher_note='bags only (recorder, offline runs)'),
)


def by_name(name):
    for topic in TOPICS + BAG_ONLY:
        if topic.name == name:
            return topic
    raise KeyError(name)


@dataclass(frozen=True)
class Service:
    """A service of the contract, offered under a node's private name (~/name)."""

    name: str
    type: str
    meaning: str


START = 'start'
RESET_ESTOP = 'reset_estop'
# one Trigger per operating mode (core/control/modes.py): common_interfaces has no service
# that takes
# a string, and a package of Python wheels cannot generate one
SET_MODE = tuple(f'set_mode/{mode}' for mode in MODES)
SERVICES = (
    Service(START, 'std_srvs/srv/Trigger', 'plant_simulator: release the brakes (the first '
            'controlled step); trajectory_publisher: start the scenario'),
    Service(RESET_ESTOP, 'std_srvs/srv/Trigger', 'release the latched e-stop, once false has '
            'been published on /exo/estop, and (plant_simulator) a lost heartbeat, once it '
            'beats again'),
    *(Service(name, 'std_srvs/srv/Trigger', f'joint_controller: switch to the operating mode '
              f'{name.split("/")[1]}, ramped (`exo-rmrctc mode {name.split("/")[1]}`)')
      for name in SET_MODE),
)


def service(name):
    for entry in SERVICES:
        if entry.name == name:
            return entry
    raise KeyError(name)


def joint_state_codec(names):
    """The /joint_states codec for these joint names, with the contract's frame_id: a
    publisher and its subscribers agree on the bytes of the header, so the subscribers'
    decode takes the codec's fast path."""
    return cdr_fixed.JointStateCodec(names, frame_id=STATE_FRAME)


def joint_command_codec(names):
    """The /exo/joint_commands codec for these joint names (io/joint_commands.py), with
    /effort_controller/commands' bound."""
    return JointCommandCodec(names, by_name(COMMANDS).fields[0].bound)


def depth(name):
    """The keep-last depth a contract topic is published with."""
    if name in LATCHED:
        return 1
    return {DIAGNOSTICS: DIAGNOSTICS_DEPTH, TF: 100}.get(name, DEPTH)


def qos_yaml(history=1, depth=1000, reliability=1, durability=2):
    """rosbag2's offered_qos_profiles text for one publisher (numeric rmw enums).

    history 1 keep_last; reliability 1 reliable, 2 best_effort; durability 1 transient_local,
    2 volatile. Durations left unspecified (0).
    """
    zero = '    sec: 0\n    nsec: 0\n'
    return (f'- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n'
            f'  durability: {durability}\n  deadline:\n{zero}  lifespan:\n{zero}'
            f'  liveliness: 1\n  liveliness_lease_duration:\n{zero}'
            '  avoid_ros_namespace_conventions: false')


def offered_qos_yaml(name):
    """The offered_qos_profiles text of a topic of the contract, as a bag records it."""
    return qos_yaml(depth=depth(name), durability=1 if name in LATCHED else 2)

