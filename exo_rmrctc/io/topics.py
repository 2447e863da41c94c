"""The topic contract of the node graph; the offline bags use the same table.

Arrays are in the configured joint order (``/**: joints``); ``/joint_states`` carries names, and
consumers match by name. Float64MultiArray topics other than the effort command put their
time stamp (s, the publisher's clock) in ``data[0]`` and declare ``layout.data_offset = 1``;
``layout.dim`` labels the fields and the joint axis.
"""
from dataclasses import dataclass

__all__ = ['Topic', 'TOPICS', 'by_name', 'qos_yaml', 'REFERENCE_FIELDS', 'MODEL_FIELDS',
           'RESTART_FIELDS', 'JOINT_STATES', 'COMMANDS', 'REFERENCE', 'MODEL_STATE',
           'MODEL_RESTART', 'FRICTION', 'DIAGNOSTICS', 'ESTOP', 'CLOCK', 'DEPTH',
           'DIAGNOSTICS_DEPTH', 'layout', 'ROBOT_DESCRIPTION', 'TF', 'TF_STATIC', 'TF_RATE_HZ',
           'BAG_ONLY', 'LATCHED', 'offered_qos_yaml', 'RECORDER_DEPTH', 'depth', 'Service',
           'SERVICES', 'START', 'RESET_ESTOP', 'service']

JOINT_STATES = '/joint_states'
MODEL_RESTART = '/exo/model_restart'
COMMANDS = '/effort_controller/commands'
REFERENCE = '/exo/reference'
MODEL_STATE = '/exo/model_state'
FRICTION = '/exo/plant/friction_torque'
DIAGNOSTICS = '/diagnostics'
ESTOP = '/exo/estop'
CLOCK = '/clock'
ROBOT_DESCRIPTION = '/robot_description'
TF = '/tf'
TF_STATIC = '/tf_static'
# topics whose last message reaches late joiners (transient local, keep last 1)
LATCHED = (ESTOP, ROBOT_DESCRIPTION, TF_STATIC)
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

REFERENCE_FIELDS = ('position', 'velocity', 'acceleration')
MODEL_FIELDS = ('position', 'velocity', 'acceleration', 'effort')
RESTART_FIELDS = ('position', 'velocity')


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    publisher: str
    rate: str
    fields: str
    units: str
    qos: str = 'reliable, volatile, keep last 1000'
    # serialized bytes between the nodes of a container, handed over in-process
    # (ros/local_bus.py): the topics of the control path
    bus: bool = True


TOPICS = (
    Topic('/joint_states', 'sensor_msgs/msg/JointState', 'plant_simulator (or a real driver)',
          'base rate (1 kHz)', 'name, position, velocity, effort (torque applied over the '
          'period that ended at the stamp)', 'rad, rad/s, N m'),
    Topic('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray', 'joint_controller',
          'base rate (1 kHz)', 'data[7]: torque command (JointGroupEffortController)', 'N m'),
    Topic('/exo/reference', 'std_msgs/msg/Float64MultiArray', 'trajectory_publisher',
          'model rate (100 Hz; rate_ratio)',
          'data[0] t; then 3 x 7: position, velocity, acceleration',
          's; rad, rad/s, rad/s^2'),
    Topic('/exo/model_state', 'std_msgs/msg/Float64MultiArray', 'model_node',
          'model rate (100 Hz)', 'data[0] tick time; then 4 x 7: position, velocity, '
          'acceleration (held until the next tick), effort = tau_M', 's; rad, rad/s, rad/s^2, '
          'N m'),
    Topic('/exo/model_restart', 'std_msgs/msg/Float64MultiArray', 'joint_controller',
          'on leaving a safe period of model_restart_after_s or longer',
          'data[0] t; then 2 x 7: the measured position and velocity the reference model '
          'restarts from', 's; rad, rad/s'),
    Topic('/exo/plant/friction_torque', 'std_msgs/msg/Float64MultiArray', 'plant_simulator',
          '100 Hz (friction_ratio; offline bags: 1 kHz)',
          'data[0] t; then 7: mean friction torque over the period from t (simulator only)',
          's; N m'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'every node', '1 Hz',
          'loop rate, period p50/p99/max, overruns, cycles missed, input ages, rejected and '
          'lost messages, mode', '-', qos='reliable, volatile, keep last 10', bus=False),
    Topic('/exo/estop', 'std_msgs/msg/Bool', 'the operator (a button, a supervisor, '
          '`exo-rmrctc estop`)', 'on change', 'data: true engages the e-stop (latched until '
          '~/reset_estop on joint_controller and plant_simulator, with false published)', '-',
          qos='reliable, transient local, keep last 1', bus=False),
    Topic('/clock', 'rosgraph_msgs/msg/Clock', 'plant_simulator (lockstep mode only)',
          'every clock_ratio steps (100 Hz of sim time)', 'simulation time', 's'),
    Topic('/robot_description', 'std_msgs/msg/String', 'plant_simulator (as '
          'robot_state_publisher does)', 'once, latched', "the plant's URDF (z-up, viewer "
          'geometry; docs/model.md)', 'm, kg', qos='reliable, transient local, keep last 1',
          bus=False),
)

# Written into every bag (by the recorder and the offline bag writer), not published: they
# are computed from /robot_description and /joint_states (io/tf.py), as robot_state_publisher
# would publish them on a live Jazzy host.
BAG_ONLY = (
    Topic('/tf', 'tf2_msgs/msg/TFMessage', 'bags only (recorder, offline runs)',
          'TF_RATE_HZ (100 Hz) of /joint_states stamps', 'one transform per joint, parent -> '
          'child link', 'm, quaternion', qos='reliable, volatile, keep last 100', bus=False),
    Topic('/tf_static', 'tf2_msgs/msg/TFMessage', 'bags only (recorder, offline runs)',
          'once', 'the fixed joints (base_link -> pelvis)', 'm, quaternion',
          qos='reliable, transient local, keep last 1', bus=False),
)


@dataclass(frozen=True)
class Service:
    """A service of the contract, offered under a node's private name (~/name)."""

    name: str
    type: str
    meaning: str


START = 'start'
RESET_ESTOP = 'reset_estop'
SERVICES = (
    Service(START, 'std_srvs/srv/Trigger', 'plant_simulator: release the brakes (the first '
            'controlled step); trajectory_publisher: start the scenario'),
    Service(RESET_ESTOP, 'std_srvs/srv/Trigger', 'release the latched e-stop, once false has '
            'been published on /exo/estop (joint_controller, plant_simulator)'),
)


def service(name):
    for entry in SERVICES:
        if entry.name == name:
            return entry
    raise KeyError(name)


def layout(fields, n):
    """layout.dim of a stamped Float64MultiArray: [(label, size, stride)] for its field and
    joint axes (the joint axis alone when fields is empty); data_offset is 1."""
    joint = ('joint', n, n)
    if not fields:
        return [joint]
    return [('field: ' + ','.join(fields), len(fields), len(fields) * n), joint]


def by_name(name):
    for topic in TOPICS + BAG_ONLY:
        if topic.name == name:
            return topic
    raise KeyError(name)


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


def depth(name):
    """The keep-last depth a contract topic is published with."""
    if name in LATCHED:
        return 1
    return {DIAGNOSTICS: DIAGNOSTICS_DEPTH, TF: 100}.get(name, DEPTH)


def offered_qos_yaml(name):
    """The offered_qos_profiles text of a topic of the contract, as a bag records it."""
    return qos_yaml(depth=depth(name), durability=1 if name in LATCHED else 2)
