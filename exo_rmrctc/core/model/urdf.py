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
limits, position, velocity and effort state interfaces, and the hardware plugin
(mock_components/GenericSystem by default; docs/hardware.md).

Visual and collision geometry are drawn from the segment dimensions, for viewers only (the
dynamics use the inertial elements): a cylinder along each of thigh and shank whose radius
gives the segment's long-axis moment (I = m r^2 / 2), a box for the foot from sole to ankle
height and the foot's length centred on its CoM, and a sphere at the hip.
"""
import math
from xml.sax.saxutils import quoteattr

import numpy as np

from exo_rmrctc.core.model.kinematics import JOINTS
from exo_rmrctc.core.model.kinematics import mdh_transform
from exo_rmrctc.core.model.kinematics import position_limits

__all__ = ['to_urdf', 'rpy_from_matrix', 'ros2_control_block', 'LINK_NAMES', 'BASE_LINK',
           'PELVIS', 'BASE_TO_PELVIS_RPY', 'MOCK_HARDWARE', 'STATE_INTERFACES',
           'COMMAND_INTERFACE']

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
_COLOUR = {'thigh': '0.25 0.45 0.8 1', 'shank': '0.25 0.6 0.8 1', 'foot': '0.3 0.3 0.35 1',
           PELVIS: '0.6 0.6 0.6 1'}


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


def _geometry(name, xyz, shape):
    """<visual> and <collision> elements of one shape at xyz (link frame, no rotation)."""
    colour = _COLOUR[name]
    return ['    <visual>',
            f'      <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>',
            f'      <geometry>{shape}</geometry>',
            f'      <material name="{name}_colour"><color rgba="{colour}"/></material>',
            '    </visual>',
            '    <collision>',
            f'      <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>',
            f'      <geometry>{shape}</geometry>',
            '    </collision>']


def _segment_geometry(model, name):
    """The viewer geometry of link `name` in its own frame (docs/model.md: link frames)."""
    subject = model.subject
    if name in ('thigh', 'shank'):
        seg = getattr(subject, name)
        radius = math.sqrt(2.0 * seg.inertia[0] / seg.mass)
        return _geometry(name, (0.0, 0.0, 0.5 * seg.length),
                         f'<cylinder radius="{radius:.6g}" length="{seg.length:.6g}"/>')
    if name == 'foot':
        foot, height = subject.foot, subject.ankle_height
        size = (height, FOOT_BREADTH_RATIO * foot.length, foot.length)
        return _geometry(name, (-0.5 * height, 0.0, foot.com),
                         f'<box size="{_fmt(size)}"/>')
    if name == PELVIS:
        return _geometry(name, (0.0, 0.0, 0.0), f'<sphere radius="{HIP_SPHERE_RADIUS:g}"/>')
    return []


def _link(name, model=None, i=None):
    body = []
    if model is not None:
        # the fixed pelvis: the bead of the first hip link, also at the hip centre
        link = 0 if i is None else i
        mass, com, inertia = model.mass[link], model.com[link], model.inertia[link]
        body += ['    <inertial>',
                 f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>',
                 f'      <mass value="{mass:.12g}"/>',
                 f'      <inertia ixx="{inertia[0, 0]:.12g}" ixy="{inertia[0, 1]:.12g}" '
                 f'ixz="{inertia[0, 2]:.12g}" iyy="{inertia[1, 1]:.12g}" '
                 f'iyz="{inertia[1, 2]:.12g}" izz="{inertia[2, 2]:.12g}"/>',
                 '    </inertial>']
    if model is not None:
        body += _segment_geometry(model, name)
    if not body:
        return [f'  <link name="{name}"/>']
    return [f'  <link name="{name}">', *body, '  </link>']


def ros2_control_block(names, effort_limit, plugin=MOCK_HARDWARE, hardware_params=None,
                       robot_name='exo_rmrctc_leg'):
    """The URDF lines of a <ros2_control> system for the joints `names`: an effort command
    interface within +-effort_limit (N m), the STATE_INTERFACES, and the hardware `plugin`
    with its {name: value} hardware_params."""
    lines = [f'  <ros2_control name={quoteattr(robot_name)} type="system">',
             '    <hardware>',
             f'      <plugin>{plugin}</plugin>',
             *(f'      <param name={quoteattr(k)}>{v}</param>'
               for k, v in (hardware_params or {}).items()),
             '    </hardware>']
    for name, limit in zip(names, effort_limit):
        lines += [f'    <joint name="{name}">',
                  f'      <command_interface name="{COMMAND_INTERFACE}">',
                  f'        <param name="min">{-limit:.12g}</param>',
                  f'        <param name="max">{limit:.12g}</param>',
                  '      </command_interface>',
                  *(f'      <state_interface name="{s}"/>' for s in STATE_INTERFACES),
                  '    </joint>']
    return lines + ['  </ros2_control>']


def to_urdf(model, effort_limit, velocity_limit, robot_name='exo_rmrctc_leg', friction=None,
            plugin=MOCK_HARDWARE, hardware_params=None):
    """URDF text for a ``LowerLimbModel``.

    Parameters
    ----------
    model : LowerLimbModel
    effort_limit : (7,) array_like, N m
    velocity_limit : (7,) array_like, rad/s
    friction : FrictionModel of the joints, for their <dynamics> (None: no such element)
    plugin, hardware_params : the <ros2_control> block's hardware (ros2_control_block)
    """
    effort = np.broadcast_to(np.asarray(effort_limit, dtype=float), (7,))
    velocity = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (7,))
    lower, upper = position_limits()
    dh = model.dh
    lines = ['<?xml version="1.0"?>',
             f'<!-- {model.subject.label}; generated by exo_rmrctc, see docs/model.md -->',
             f'<robot name={quoteattr(robot_name)}>',
             f'  <link name="{BASE_LINK}"/>',
             '  <joint name="base_to_pelvis" type="fixed">',
             f'    <parent link="{BASE_LINK}"/>',
             f'    <child link="{PELVIS}"/>',
             f'    <origin xyz="0 0 0" rpy="{_fmt(BASE_TO_PELVIS_RPY)}"/>',
             '  </joint>',
             *_link(PELVIS, model)]
    parent = PELVIS
    for i, (joint, link) in enumerate(zip(JOINTS, LINK_NAMES)):
        t = mdh_transform(dh.alpha[i], dh.a[i], dh.theta_offset[i], dh.d[i])
        lines += [f'  <joint name="{joint.name}" type="revolute">',
                  f'    <parent link="{parent}"/>',
                  f'    <child link="{link}"/>',
                  f'    <origin xyz="{_fmt(t[:3, 3])}" rpy="{_fmt(rpy_from_matrix(t[:3, :3]))}"/>',
                  '    <axis xyz="0 0 1"/>',
                  f'    <limit lower="{lower[i]:.12g}" upper="{upper[i]:.12g}" '
                  f'effort="{effort[i]:.12g}" velocity="{velocity[i]:.12g}"/>',
                  *([] if friction is None else [
                      f'    <dynamics damping="{friction.viscous[i]:.12g}" '
                      f'friction="{friction.coulomb[i]:.12g}"/>']),
                  '  </joint>',
                  *_link(link, model, i)]
        parent = link
    lines += ros2_control_block([j.name for j in JOINTS], effort, plugin, hardware_params,
                                robot_name)
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'
