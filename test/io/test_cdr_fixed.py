"""The nodes' fixed-layout codecs (io/cdr_fixed.py) against rclpy's messages, both ways."""
import numpy as np
import pytest

from exo_rmrctc.io import cdr
from exo_rmrctc.io import cdr_fixed

serialization = pytest.importorskip('rclpy.serialization')
JointState = pytest.importorskip('sensor_msgs.msg').JointState
std_msgs = pytest.importorskip('std_msgs.msg')


def test_hot_path_codecs_match_rclpy_field_for_field(rng):
    """The nodes' 1 kHz codecs: fixed layouts as byte templates, equal to rclpy's messages."""
    from rosgraph_msgs.msg import Clock

    from exo_rmrctc.core.model.kinematics import JOINT_NAMES
    from exo_rmrctc.io.arrays import layout
    from exo_rmrctc.io.topics import by_name
    from exo_rmrctc.io.topics import MODEL_STATE
    names = list(JOINT_NAMES)
    codec = cdr_fixed.JointStateCodec(names)
    pos, vel, eff = rng.normal(size=(3, 7))
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_000_000, 123_456_789
    msg.name, msg.position, msg.velocity, msg.effort = names, list(pos), list(vel), list(eff)
    ours = codec.encode(1_797_000_000_123_456_789, pos, vel, eff)
    assert serialization.deserialize_message(ours, JointState) == msg
    stamp, got_names, p2, v2, e2 = codec.decode(serialization.serialize_message(msg))
    assert stamp == 1_797_000_000_123_456_789 and got_names is None   # the fast path
    for a, b in ((p2, pos), (v2, vel), (e2, eff)):
        np.testing.assert_array_equal(a, b)
    # another order (or any other layout) goes through the general decoder, names included
    msg.name = names[::-1]
    assert codec.decode(serialization.serialize_message(msg))[1] == names[::-1]
    dims = layout(by_name(MODEL_STATE).fields, 7)
    values = rng.normal(size=29)
    arrays = cdr_fixed.ArrayCodec(29, dims, data_offset=1)
    ref = std_msgs.Float64MultiArray()
    for label, size, stride in dims:
        ref.layout.dim.append(std_msgs.MultiArrayDimension(label=label, size=size,
                                                           stride=stride))
    ref.layout.data_offset = 1
    ref.data = list(values)
    assert serialization.deserialize_message(arrays.encode(values),
                                             std_msgs.Float64MultiArray) == ref
    np.testing.assert_array_equal(arrays.decode(serialization.serialize_message(ref)), values)
    ref.layout.dim = []                      # another layout: the general decoder
    np.testing.assert_array_equal(arrays.decode(serialization.serialize_message(ref)), values)
    with pytest.raises(ValueError):
        arrays.encode(values[:5])
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 12, 5
    assert serialization.deserialize_message(cdr.encode_clock(12_000_000_005), Clock) == clock
    assert cdr.decode_clock(serialization.serialize_message(clock)) == 12_000_000_005
