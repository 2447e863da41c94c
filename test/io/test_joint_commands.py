"""The effort commands as a JointState (io/joint_commands.py): a topic-based ros2_control
hardware interface's form of /effort_controller/commands."""
import math

import numpy as np
import pytest

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.io import cdr
from exo_rmrctc.io import topics

LEG = list(JOINT_NAMES)


def test_commands_of_more_joints_in_another_order_are_selected_by_name():
    codec = topics.joint_command_codec(LEG)
    names = ['right_knee', *LEG[::-1]]
    effort = np.array([99.0, *np.arange(7.0)[::-1]])
    for _ in range(2):                                  # the order kept, then reused
        values, reason = codec.decode(codec.encode(5, effort, names))
        assert reason is None
        np.testing.assert_array_equal(values, np.arange(7.0))
    values, reason = codec.decode(codec.encode(5, np.arange(7.0)))     # the leg's own order
    assert reason is None and values.tolist() == list(range(7))


@pytest.mark.parametrize('names, effort, reason', [
    ([], [], 'empty'),
    (LEG[:6], np.zeros(6), 'joint_names'),
    (LEG + LEG[:1], np.zeros(8), 'joint_names'),
    (LEG, np.zeros(6), 'wrong_length'),
    (LEG, [0, 0, math.nan, 0, 0, 0, 0], 'non_finite'),
    (LEG, [0, 0, 0, 0, 0, 0, 1e4], 'out_of_range'),
])
def test_bad_commands_are_rejected_with_their_reason(names, effort, reason):
    codec = topics.joint_command_codec(LEG)
    data = cdr.encode_joint_state(1, names, [], [], effort)
    assert codec.decode(data) == (None, reason)


def test_bytes_that_are_no_joint_state_are_malformed():
    assert topics.joint_command_codec(LEG).decode(b'\x00\x01\x00\x00\x05') == (None,
                                                                               'malformed')
    assert topics.joint_command_codec(LEG).bound == topics.MAX_EFFORT
