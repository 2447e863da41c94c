"""The effort commands as a sensor_msgs/JointState: names and effort, position and velocity
empty, the way ros2_control's topic-based hardware interfaces send a controller_manager's
commands to a robot over a topic (docs/hardware.md).

decode(data) -> (effort (n,) N m in the expected joint order, None) or (None, reason), with
the checks of every command (docs/safety.md): bytes that do not decode are ``malformed``, no
joints ``empty``, a missing or repeated expected joint ``joint_names`` (other joints are
ignored: a hardware interface may command more of the robot), an effort array of another
length than the names ``wrong_length``, and values not finite or beyond the bound
``non_finite`` and ``out_of_range``, as for /effort_controller/commands.
"""
import numpy as np

from exo_rmrctc.core.safety.checks import match_names
from exo_rmrctc.core.safety.checks import value_reason
from exo_rmrctc.io import cdr

__all__ = ['JointCommandCodec']


class JointCommandCodec:
    """The JointState effort commands of the joints `names`, each within +-bound (N m)."""

    def __init__(self, names, bound, frame_id=''):
        self.names = list(names)
        self.bound = float(bound)
        self.frame_id = frame_id
        self._seen = None            # the last name list, and its order
        self._order = None

    def encode(self, stamp_ns, effort, names=None):
        names = self.names if names is None else list(names)
        return cdr.encode_joint_state(stamp_ns, names, [], [], effort, frame_id=self.frame_id)

    def decode(self, data):
        try:
            _stamp, names, _position, _velocity, effort = cdr.decode_joint_state(data)
        except cdr.MALFORMED:
            return None, 'malformed'
        if not names:
            return None, 'empty'
        if names != self._seen:
            order = match_names(self.names, names)
            if order is None:
                return None, 'joint_names'
            self._seen, self._order = list(names), order
        if len(effort) != len(names):
            return None, 'wrong_length'
        values = np.asarray(effort, dtype=float)[self._order]
        why = value_reason(values, 0, self.bound)
        return (None, why) if why is not None else (values, None)
