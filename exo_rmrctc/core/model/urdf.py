"""URDF of the leg: the same chain, frames and inertial parameters as ``LowerLimbModel``.

The root is ``base_link`` (REP-103: x forward, y left, z up), fixed to the pelvis, which is the
model's frame 0 (x0 up, z0 forward, y0 medial: to the right for this left leg); so consumers
with the standard gravity along -z get the model's dynamics. ``base_link`` sits at the hip
joint centre. Each joint's origin is the modified-DH transform of its frame at q = 0
(RotX(alpha) TransX(a) RotZ(theta_offset) TransZ(d)), its axis z, so URDF joint positions
equal q. Every link that moves has an <inertial> element: the intermediate links (1, 2, 4, 6)
their beads (core/model/dynamics.py), so that the file loads in MuJoCo with its stock compiler
options and survives sdformat's URDF conversion, which drops a link without mass together with
its parent joint and the chain below it. The fixed pelvis carries a bead as well: sdformat
lumps it into base_link, the root, which it would drop too if massless; a fixed link changes
no M(q) or G(q).

Each joint's <dynamics damping friction> is the friction model's viscous f and Coulomb T_C
(what a URDF can say of Eq 41: MuJoCo's URDF compiler reads them as the joint's damping and
frictionloss, sdformat as the SDF joint's damping and friction), and a <ros2_control> system block
declares the 7 joints to a controller_manager: an effort command interface within the effort
limits, position, velocity and effort state interfaces, and a ``Ros2Control``'s hardware
(mock_components/GenericSystem by default), <param>s, initial values, transmissions, liveness
GPIOs and name prefix (docs/hardware.md): ``ros2_control_from`` reads these from a YAML file
and options, refusing what ros2_control's parser would refuse or silently misread.

Visual and collision geometry are drawn from the segment dimensions, for viewers only (the
dynamics use the inertial elements): a cylinder along each of thigh and shank whose radius
gives the segment's long-axis moment (I = m r^2 / 2), a box for the foot from sole to ankle
height and the foot's length centred on its CoM, and a sphere at the hip.
"""
import dataclasses
import math
import re
from xml.sax.saxutils import escape
from xml.sax.saxutils import quoteattr

import numpy as np

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import JOINTS
from exo_rmrctc.core.model.kinematics import mdh_transform
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.param_spec import read_yaml

__all__ = ['to_urdf', 'rpy_from_matrix', 'ros2_control_block', 'Ros2Control',
           'ros2_control_from', 'LINK_NAMES', 'BASE_LINK', 'PELVIS', 'BASE_TO_PELVIS_RPY',
           'MOCK_HARDWARE', 'STATE_INTERFACES', 'COMMAND_INTERFACE', 'TRANSMISSION_PLUGIN',
           'JOINT_ROLE', 'ACTUATOR_ROLE', 'LIVENESS_GPIOS', 'ASSIGNMENTS', 'ROS2_CONTROL_KEYS']

BASE_LINK = 'base_link'
PELVIS = 'pelvis'
# pelvis axes in base_link: x0 = +z (up), y0 = -y (medial for a left leg), z0 = +x (forward)
BASE_TO_PELVIS_RPY = (0.0, -0.5 * math.pi, math.pi)
LINK_NAMES = ('hip_abduction_link', 'hip_flexion_link', 'thigh', 'knee_flexion_link', 'shank',
              'ankle_dorsiflexion_link', 'foot')
# foot breadth / foot length, a typical adult ratio (viewer geometry only)
FOOT_BREADTH_RATIO = 0.38
HIP_SPHERE_RADIUS = 0.06   # m
# ros2_control's mock hardware: mirrors the commands, for a controller_manager without a leg
MOCK_HARDWARE = 'mock_components/GenericSystem'
COMMAND_INTERFACE = 'effort'
STATE_INTERFACES = ('position', 'velocity', 'effort')
# one joint to one motor; the parser requires a role on a transmission's <joint> and
# <actuator>, named here as ros2_control's own test descriptions name a simple transmission's
TRANSMISSION_PLUGIN = 'transmission_interface/SimpleTransmission'
JOINT_ROLE = 'joint1'
ACTUATOR_ROLE = 'actuator1'
# (gpio, interface tag, interface) of docs/hardware.md's "Liveness", as
# config/ros2_controllers.yaml's liveness_controller and driver_liveness_broadcaster name them
LIVENESS_GPIOS = (('controller_liveness', 'command_interface', 'count'),
                  ('exo_driver', 'state_interface', 'measurements'))
# the maps of a --ros2-control file, each with the form of one of its entries as an option
ASSIGNMENTS = {'hardware_params': 'NAME=VALUE', 'joint_params': 'JOINT/NAME=VALUE',
               'gear_ratios': 'JOINT=RATIO', 'initial_state': 'JOINT/INTERFACE=VALUE',
               'initial_command': 'JOINT/INTERFACE=VALUE'}
_DEPTH = {key: form.count('/') + 1 for key, form in ASSIGNMENTS.items()}
_PLUGIN = re.compile(r'[A-Za-z_]\w*((/|::)[A-Za-z_]\w*)+')
_PARAM = re.compile(r'[A-Za-z_][\w.-]*')
# the prefix starts TF frame ids and ros2_control's `joint/interface` names: no '/'
_PREFIX = re.compile(r'([A-Za-z][A-Za-z0-9_]*)?')
_SCALARS = {
    'hardware_plugin': (lambda v: isinstance(v, str) and _PLUGIN.fullmatch(v),
                        'be a plugin class name such as mock_components/GenericSystem'),
    'prefix': (lambda v: isinstance(v, str) and _PREFIX.fullmatch(v),
               'be empty or a name of letters, digits and _ that starts with a letter'),
    'liveness_gpio': (lambda v: isinstance(v, bool), 'be true or false')}
_COLOUR = {'thigh': '0.25 0.45 0.8 1', 'shank': '0.25 0.6 0.8 1', 'foot': '0.3 0.3 0.35 1',
           PELVIS: '0.6 0.6 0.6 1'}


@dataclasses.dataclass(frozen=True)
class Ros2Control:
    """What the <ros2_control> block declares besides each joint's interfaces.

    hardware_plugin : pluginlib class name of the hardware
    hardware_params : {name: text}, the <hardware>'s <param>s
    joint_params : {joint: {name: text}}, a joint's own <param>s
    gear_ratios : {joint: ratio}, a SimpleTransmission of that mechanical_reduction (> 0)
    initial_state, initial_command : {joint: {interface: value}}, the interfaces'
        initial_value <param>s (without one, ros2_control's Handle starts at NaN)
    prefix : put before every link and joint name ('': none)
    liveness_gpio : declare LIVENESS_GPIOS
    The joints are the leg's JOINT_NAMES, without the prefix.
    """
    hardware_plugin: str = MOCK_HARDWARE
    hardware_params: dict = dataclasses.field(default_factory=dict)
    joint_params: dict = dataclasses.field(default_factory=dict)
    gear_ratios: dict = dataclasses.field(default_factory=dict)
    initial_state: dict = dataclasses.field(default_factory=dict)
    initial_command: dict = dataclasses.field(default_factory=dict)
    prefix: str = ''
    liveness_gpio: bool = True


ROS2_CONTROL_KEYS = tuple(f.name for f in dataclasses.fields(Ros2Control))


class _Entry:
    """A value of a --ros2-control file or of an option; an error names its key path, or the
    option and its text."""

    def __init__(self, key, parts, value, source, text=None):
        self.key, self.parts, self.value, self.source, self.text = key, parts, value, source, text

    def error(self, why, at=None):
        """ValueError for the key part at index `at` (None: for the value)."""
        if self.text is not None:
            return ValueError(f'{self.source} must {why} ({self.source}: {self.text})')
        field = '.'.join((self.key, *self.parts[:len(self.parts) if at is None else at]))
        value = self.value if at is None else self.parts[at]
        return ValueError(f'{self.source}: {field} must {why} ({field}: {value})')


def _flatten(key, parts, value, source):
    if len(parts) == _DEPTH.get(key, 0):
        return [_Entry(key, parts, value, source)]
    if value is None:       # `hardware_params:` with nothing under it: an empty map
        return []
    if not isinstance(value, dict):
        field = '.'.join((key, *parts))
        raise ValueError(f'{source}: {field} must be a mapping, {ASSIGNMENTS[key]} as nested '
                         f'keys ({field}: {value})')
    return [entry for name, below in value.items()
            for entry in _flatten(key, (*parts, str(name)), below, source)]


def _file_entries(path):
    # the parameter files' reader and its messages; an empty file is {}, no settings
    doc = read_yaml(path)
    keys = ', '.join(ROS2_CONTROL_KEYS)
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: the file must be a mapping of {keys} '
                         f'(file: {type(doc).__name__})')
    unknown = [key for key in doc if key not in ROS2_CONTROL_KEYS]
    if unknown:
        raise ValueError(f'{path}: each key must be one of {keys} (key: {unknown[0]})')
    return [entry for key, value in doc.items() for entry in _flatten(key, (), value, path)]


def _option_entries(key, option, value):
    if key not in ASSIGNMENTS:
        return [_Entry(key, (), value, option, text=value)]
    entries = []
    for text in value:
        head, equals, assigned = text.partition('=')
        parts = tuple(head.split('/', _DEPTH[key] - 1))
        if not equals or len(parts) != _DEPTH[key] or not all(parts):
            raise ValueError(f'{option} must be {ASSIGNMENTS[key]} ({option}: {text})')
        entries.append(_Entry(key, parts, assigned, option, text=text))
    return entries


def _number(value):
    """The float of a number or its text (NaN for anything else)."""
    try:
        return math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        return math.nan


def _checked(entry):
    """The value of an entry as Ros2Control holds it; ValueError for what ros2_control would
    refuse, or read as something else than was meant."""
    key, parts, value = entry.key, entry.parts, entry.value
    if key in _SCALARS:
        valid, why = _SCALARS[key]
        if not valid(value):
            raise entry.error(why)
        return value
    if key != 'hardware_params' and parts[0] not in JOINT_NAMES:
        raise entry.error(f'name a joint of the leg, one of {", ".join(JOINT_NAMES)}', 0)
    if key in ('hardware_params', 'joint_params'):
        if not _PARAM.fullmatch(parts[-1]):
            raise entry.error("be a name of letters, digits, '_', '.' and '-'", len(parts) - 1)
        if isinstance(value, bool):     # YAML's true, as ros2_control's parse_bool reads it
            return 'true' if value else 'false'
        if not isinstance(value, (str, int, float)) or str(value).strip() == '':
            raise entry.error('be a text or a number')
        return str(value)
    number = _number(value)
    if key == 'gear_ratios':
        if not (math.isfinite(number) and number > 0.0):
            raise entry.error('be a number > 0')
        return number
    interfaces = STATE_INTERFACES if key == 'initial_state' else (COMMAND_INTERFACE,)
    if parts[1] not in interfaces:
        raise entry.error(f'name an interface of the joint, {", ".join(interfaces)}', 1)
    if not math.isfinite(number):
        raise entry.error('be a finite number')
    return number


def ros2_control_from(path=None, options=()):
    """The Ros2Control of a YAML file of ROS2_CONTROL_KEYS (path; None: no file) and of the
    command line's options on top: (key, option, value) each, value the text of a scalar or
    a list of texts of the form ASSIGNMENTS[key] (None or empty: not given). The options win,
    a map's per entry. ValueError naming the field and the value."""
    entries = [] if path is None else _file_entries(path)
    for key, option, value in options:
        if value is not None and value != []:
            entries += _option_entries(key, option, value)
    values = {}
    for entry in entries:
        *above, last = (entry.key, *entry.parts)
        node = values
        for name in above:
            node = node.setdefault(name, {})
        node[last] = _checked(entry)
    return Ros2Control(**values)


def rpy_from_matrix(r):

    """URDF roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix (3, 3)."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.cos(pitch) > 1e-9:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put the whole rotation about z into yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def _fmt(values):
    return ' '.join(f'{0.0 if abs(v) < 1e-15 else v:.12g}' for v in values)


def _geometry(name, xyz, shape, prefix):
    """<visual> and <collision> elements of one shape at xyz (link frame, no rotation)."""
    colour = _COLOUR[name]
    return ['    <visual>',
            f'      <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>',
            f'      <geometry>{shape}</geometry>',
            f'      <material name="{prefix}{name}_colour"><color rgba="{colour}"/></material>',
            '    </visual>',
            '    <collision>',
            f'      <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>',
            f'      <geometry>{shape}</geometry>',
            '    </collision>']


def _segment_geometry(model, name, prefix):
    """The viewer geometry of link `name` in its own frame (docs/model.md: link frames)."""
    subject = model.subject
    if name in ('thigh', 'shank'):
        seg = getattr(subject, name)
        radius = math.sqrt(2.0 * seg.inertia[0] / seg.mass)
        return _geometry(name, (0.0, 0.0, 0.5 * seg.length),
                         f'<cylinder radius="{radius:.6g}" length="{seg.length:.6g}"/>', prefix)
    if name == 'foot':
        foot, height = subject.foot, subject.ankle_height
        size = (height, FOOT_BREADTH_RATIO * foot.length, foot.length)
        return _geometry(name, (-0.5 * height, 0.0, foot.com),
                         f'<box size="{_fmt(size)}"/>', prefix)
    if name == PELVIS:
        return _geometry(name, (0.0, 0.0, 0.0), f'<sphere radius="{HIP_SPHERE_RADIUS:g}"/>',
                         prefix)
    return []


def _link(name, model, i, prefix):
    # the fixed pelvis (i None): the bead of the first hip link, also at the hip centre
    link = 0 if i is None else i
    mass, com, inertia = model.mass[link], model.com[link], model.inertia[link]
    return [f'  <link name="{prefix}{name}">',
            '    <inertial>',
            f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>',
            f'      <mass value="{mass:.12g}"/>',
            f'      <inertia ixx="{inertia[0, 0]:.12g}" ixy="{inertia[0, 1]:.12g}" '
            f'ixz="{inertia[0, 2]:.12g}" iyy="{inertia[1, 1]:.12g}" '
            f'iyz="{inertia[1, 2]:.12g}" izz="{inertia[2, 2]:.12g}"/>',
            '    </inertial>',
            *_segment_geometry(model, name, prefix),
            '  </link>']


def _interface(tag, name, params):
    """A command or state interface element with its {name: text} <param>s."""
    if not params:
        return [f'      <{tag} name="{name}"/>']
    return [f'      <{tag} name="{name}">', *_params(params, '        '), f'      </{tag}>']


def _params(params, indent):
    return [f'{indent}<param name={quoteattr(k)}>{escape(v)}</param>' for k, v in params.items()]


def _initial(values, joint, interface):
    value = values.get(joint, {}).get(interface)
    return {} if value is None else {'initial_value': f'{value:.12g}'}


def ros2_control_block(effort_limit, ros2_control=None, robot_name='exo_rmrctc_leg'):
    """The URDF lines of a <ros2_control> system for the leg's joints: an effort command
    interface within +-effort_limit ((7,) N m), the STATE_INTERFACES, and what the
    Ros2Control adds (None: the defaults), in ros2_control's tags (component_parser.cpp)."""
    spec = Ros2Control() if ros2_control is None else ros2_control
    prefix = spec.prefix
    lines = [f'  <ros2_control name={quoteattr(robot_name)} type="system">',
             '    <hardware>',
             f'      <plugin>{spec.hardware_plugin}</plugin>',
             *_params(spec.hardware_params, '      '),
             '    </hardware>']
    for name, limit in zip(JOINT_NAMES, effort_limit):
        command = {'min': f'{-limit:.12g}', 'max': f'{limit:.12g}',
                   **_initial(spec.initial_command, name, COMMAND_INTERFACE)}
        lines += [f'    <joint name="{prefix}{name}">',
                  *_interface('command_interface', COMMAND_INTERFACE, command),
                  *(line for state in STATE_INTERFACES for line in _interface(
                      'state_interface', state, _initial(spec.initial_state, name, state))),
                  *_params(spec.joint_params.get(name, {}), '      '),
                  '    </joint>']
    if spec.liveness_gpio:
        for gpio, tag, interface in LIVENESS_GPIOS:
            lines += [f'    <gpio name="{gpio}">', f'      <{tag} name="{interface}"/>',
                      '    </gpio>']
    for name in (n for n in JOINT_NAMES if n in spec.gear_ratios):
        # SimpleTransmissionLoader takes the reduction of the transmission's first joint
        lines += [f'    <transmission name="{prefix}{name}_transmission">',
                  f'      <plugin>{TRANSMISSION_PLUGIN}</plugin>',
                  f'      <actuator name="{prefix}{name}_motor" role="{ACTUATOR_ROLE}"/>',
                  f'      <joint name="{prefix}{name}" role="{JOINT_ROLE}">',
                  f'        <mechanical_reduction>{spec.gear_ratios[name]:.12g}'
                  '</mechanical_reduction>',
                  '      </joint>',
                  '    </transmission>']
    return lines + ['  </ros2_control>']


def to_urdf(model, effort_limit, velocity_limit, robot_name='exo_rmrctc_leg', friction=None,
            ros2_control=None):
    """URDF text for a ``LowerLimbModel``.

    Parameters
    ----------
    model : LowerLimbModel
    effort_limit : (7,) array_like, N m
    velocity_limit : (7,) array_like, rad/s
    friction : FrictionModel of the joints, for their <dynamics> (None: no such element)
    ros2_control : Ros2Control, the <ros2_control> block's hardware, transmissions, GPIOs and
        the names' prefix (None: Ros2Control())
    """
    p = '' if ros2_control is None else ros2_control.prefix
    effort = np.broadcast_to(np.asarray(effort_limit, dtype=float), (7,))
    velocity = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (7,))
    lower, upper = position_limits()
    dh = model.dh
    lines = ['<?xml version="1.0"?>',
             f'<!-- {model.subject.label}; generated by exo_rmrctc, see docs/model.md -->',
             f'<robot name={quoteattr(robot_name)}>',
             f'  <link name="{p}{BASE_LINK}"/>',
             f'  <joint name="{p}base_to_pelvis" type="fixed">',
             f'    <parent link="{p}{BASE_LINK}"/>',
             f'    <child link="{p}{PELVIS}"/>',
             f'    <origin xyz="0 0 0" rpy="{_fmt(BASE_TO_PELVIS_RPY)}"/>',
             '  </joint>',
             *_link(PELVIS, model, None, p)]
    parent = PELVIS
    for i, (joint, link) in enumerate(zip(JOINTS, LINK_NAMES)):
        t = mdh_transform(dh.alpha[i], dh.a[i], dh.theta_offset[i], dh.d[i])
        lines += [f'  <joint name="{p}{joint.name}" type="revolute">',
                  f'    <parent link="{p}{parent}"/>',
                  f'    <child link="{p}{link}"/>',
                  f'    <origin xyz="{_fmt(t[:3, 3])}" rpy="{_fmt(rpy_from_matrix(t[:3, :3]))}"/>',
                  '    <axis xyz="0 0 1"/>',
                  f'    <limit lower="{lower[i]:.12g}" upper="{upper[i]:.12g}" '
                  f'effort="{effort[i]:.12g}" velocity="{velocity[i]:.12g}"/>',
                  *([] if friction is None else [
                      f'    <dynamics damping="{friction.viscous[i]:.12g}" '
                      f'friction="{friction.coulomb[i]:.12g}"/>']),
                  '  </joint>',
                  *_link(link, model, i, p)]
        parent = link
    lines += ros2_control_block(effort, ros2_control, robot_name)
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'
