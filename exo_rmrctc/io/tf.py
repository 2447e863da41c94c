"""/tf and /tf_static from a URDF and joint positions, as robot_state_publisher computes them.

``TransformTree`` reads the joints of a URDF (revolute, continuous, prismatic, fixed: origin
xyz/rpy and axis). Fixed joints give the static transforms, published once on /tf_static;
the others give one transform each for a set of joint positions, matched by name, on /tf.
Frames are the URDF's link names, each transform parent -> child as in the URDF. The graph's
bags carry both (the recorder and the offline bag writer compute them from /joint_states),
so a viewer draws the leg from a bag alone; on a live Jazzy host, robot_state_publisher does
the same from /robot_description (docs/bags.md).
"""
import math
import xml.etree.ElementTree as ET

import numpy as np

from exo_rmrctc.io import cdr
from exo_rmrctc.io import cdr_fixed

__all__ = ['TransformTree', 'JointStateTf', 'quaternion_from_matrix', 'TF_MESSAGE_DEFINITION']

# tf2_msgs/msg/TFMessage.msg (the type's whole definition; tf2_msgs is not installable as a
# Python package here, its dependencies come from the installed geometry_msgs)
TF_MESSAGE_DEFINITION = 'geometry_msgs/TransformStamped[] transforms\n'
_MOVABLE = ('revolute', 'continuous', 'prismatic')


def quaternion_from_matrix(r):
    """(x, y, z, w), w >= 0, of a rotation matrix (3, 3)."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax([r[0, 0], r[1, 1], r[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = (*v, (r[k, j] - r[j, k]) / s)
    q = np.array(q)
    return q if q[3] >= 0.0 else -q


def _rpy_matrix(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_rotation(axis, angle):
    """Rodrigues: the rotation (3, 3) by angle (rad) about a unit axis."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return np.array([[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                     [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                     [t * x * z - s * y, t * y * z + s * x, t * z * z + c]])


def _floats(text, default):
    return np.array([float(v) for v in text.split()]) if text else np.array(default, float)


class _Joint:
    def __init__(self, element):
        self.name = element.get('name')
        self.kind = element.get('type')
        self.parent = element.find('parent').get('link')
        self.child = element.find('child').get('link')
        origin = element.find('origin')
        xyz = _floats(origin.get('xyz') if origin is not None else '', (0, 0, 0))
        rpy = _floats(origin.get('rpy') if origin is not None else '', (0, 0, 0))
        self.translation = xyz
        self.rotation = _rpy_matrix(*rpy)
        axis = element.find('axis')
        a = _floats(axis.get('xyz') if axis is not None else '', (1, 0, 0))
        self.axis = a / np.linalg.norm(a)

    def transform(self, position):
        """(translation (3,), rotation (3, 3)) of the child in the parent at `position`."""
        if self.kind == 'prismatic':
            return self.translation + self.rotation @ (self.axis * position), self.rotation
        return self.translation, self.rotation @ _axis_rotation(self.axis, position)


class TransformTree:
    """The joints of a URDF, and the transforms they give."""

    def __init__(self, urdf_text):
        try:
            root = ET.fromstring(urdf_text)
        except ET.ParseError as exc:
            raise ValueError(f'robot description must be URDF XML ({exc})') from None
        if root.tag != 'robot':
            raise ValueError(f'robot description must be a <robot> (root: {root.tag!r})')
        joints = [_Joint(j) for j in root.findall('joint')]
        self.fixed = [j for j in joints if j.kind == 'fixed']
        self.movable = [j for j in joints if j.kind in _MOVABLE]
        self.joint_names = [j.name for j in self.movable]

    def static_transforms(self, stamp_ns):
        """For /tf_static: [(stamp_ns, parent, child, translation, quaternion)]."""
        return [(stamp_ns, j.parent, j.child, j.translation, quaternion_from_matrix(j.rotation))
                for j in self.fixed]

    def transforms(self, stamp_ns, names, positions):
        """For /tf: one transform per movable joint named in `names` (positions in the same
        order); joints the message does not name are left out, as robot_state_publisher
        does."""
        index = {name: i for i, name in enumerate(names)}
        out = []
        for j in self.movable:
            i = index.get(j.name)
            if i is None:
                continue
            translation, rotation = j.transform(float(positions[i]))
            out.append((stamp_ns, j.parent, j.child, translation,
                        quaternion_from_matrix(rotation)))
        return out


def _left_product_matrix(a):
    """The matrix (4, 4) L with L @ b = a b (Hamilton product, quaternions as x, y, z, w)."""
    x, y, z, w = a
    return np.array([[w, -z, y, x], [z, w, -x, y], [-y, x, w, z], [-x, -y, -z, w]])


class JointStateTf:
    """The /tf_static and /tf messages (CDR bytes) of a /joint_states stream, /tf at most
    rate_hz: a state gets transforms when its stamp enters a new 1/rate_hz slot of time
    after the last one sent.

    The recorder calls message() for every state it records, so the movable joints' fixed
    parts (origins as quaternions, axes, the message's byte layout) are prepared once and a
    state costs a few array operations; TransformTree.transforms gives the same numbers."""

    def __init__(self, urdf_text, rate_hz):
        if not rate_hz > 0.0:
            raise ValueError(f'rate_hz must be > 0 (rate_hz: {rate_hz})')
        self.tree = TransformTree(urdf_text)
        self.period_ns = int(round(1e9 / rate_hz))
        self._slot = None
        joints = self.tree.movable
        self._origin = np.array([_left_product_matrix(quaternion_from_matrix(j.rotation))
                                 for j in joints])
        self._origin_r = np.array([j.rotation for j in joints])
        self._axis = np.array([j.axis for j in joints])
        self._translation = np.array([j.translation for j in joints])
        self._prismatic = np.array([j.kind == 'prismatic' for j in joints])
        self._any_prismatic = bool(self._prismatic.any())
        self._codec = cdr_fixed.TfMessageCodec([j.parent for j in joints],
                                               [j.child for j in joints])
        self._names = None
        self._index = None

    def static_message(self, stamp_ns):
        return cdr.encode_tf_message(self.tree.static_transforms(stamp_ns))

    def due(self, stamp_ns):
        """Whether a state stamped stamp_ns would get transforms."""
        return self._slot is None or stamp_ns // self.period_ns > self._slot

    def message(self, stamp_ns, names, positions):
        """The /tf message for this state (every movable joint named, in any order), or None
        between slots or when the state does not name every movable joint."""
        if not self.due(stamp_ns):
            return None
        if names is not self._names:
            index = {name: i for i, name in enumerate(names)}
            if any(name not in index for name in self.tree.joint_names):
                return None
            self._names = names
            self._index = np.array([index[name] for name in self.tree.joint_names])
        position = np.asarray(positions, dtype=float)[self._index]
        self._slot = stamp_ns // self.period_ns
        translation = self._translation
        half = 0.5 * position
        if self._any_prismatic:
            half = np.where(self._prismatic, 0.0, half)
            slide = np.einsum('jab,jb->ja', self._origin_r, self._axis * position[:, None])
            translation = translation + np.where(self._prismatic[:, None], slide, 0.0)
        turn = np.empty((len(half), 4))
        turn[:, :3] = self._axis * np.sin(half)[:, None]
        turn[:, 3] = np.cos(half)
        rotation = np.einsum('jab,jb->ja', self._origin, turn)
        return self._codec.encode(stamp_ns, translation, rotation)
