"""Our CDR against rclpy's, both ways. Not byte equality: Fast CDR leaves alignment padding
uninitialised and rclpy's buffer may carry a stray tail (both seen here)."""
import numpy as np
import pytest

from exo_rmrctc.io import cdr

serialization = pytest.importorskip('rclpy.serialization')
JointState = pytest.importorskip('sensor_msgs.msg').JointState
std_msgs = pytest.importorskip('std_msgs.msg')


@pytest.mark.parametrize('n', [0, 1, 7])
def test_joint_state_matches_rclpy_both_ways(rng, n):
    names = [f'joint_{i}' * (i + 1) for i in range(n)]
    pos, vel, eff = rng.normal(size=(3, n))
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_000_678
    msg.header.frame_id = 'base'
    msg.name, msg.position, msg.velocity, msg.effort = names, list(pos), list(vel), list(eff)
    ours = cdr.encode_joint_state(12_345_000_678, names, pos, vel, eff, frame_id='base')
    theirs = serialization.serialize_message(msg)
    assert serialization.deserialize_message(ours, JointState) == msg
    stamp, n2, p2, v2, e2 = cdr.decode_joint_state(theirs)
    assert stamp == 12_345_000_678 and n2 == names
    np.testing.assert_array_equal(p2, pos)
    np.testing.assert_array_equal(v2, vel)
    np.testing.assert_array_equal(e2, eff)


@pytest.mark.parametrize('dims', [[], [('joint', 7, 7)], [('field: a,b', 2, 14), ('joint', 7, 7)]])
def test_multi_array_matches_rclpy_both_ways(rng, dims):
    data = rng.normal(size=15)
    msg = std_msgs.Float64MultiArray()
    for label, size, stride in dims:
        d = std_msgs.MultiArrayDimension()
        d.label, d.size, d.stride = label, size, stride
        msg.layout.dim.append(d)
    msg.layout.data_offset = 1
    msg.data = list(data)
    ours = cdr.encode_float64_multi_array(data, dims, data_offset=1)
    theirs = serialization.serialize_message(msg)
    assert serialization.deserialize_message(ours, std_msgs.Float64MultiArray) == msg
    dims2, offset, data2 = cdr.decode_float64_multi_array(theirs)
    assert dims2 == [tuple(d) for d in dims] and offset == 1
    np.testing.assert_array_equal(data2, data)


def test_diagnostic_array_matches_rclpy_both_ways():
    from diagnostic_msgs.msg import DiagnosticArray
    from diagnostic_msgs.msg import DiagnosticStatus
    from diagnostic_msgs.msg import KeyValue
    statuses = [(2, 'plant_simulator', 'SAFE TORQUE (e-stop)', 'exo_rmrctc',
                 [('mode', 'x'), ('rate_hz', '999.8')]), (0, 'recorder', '', 'h', [])]
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 7
    msg.status = [DiagnosticStatus(level=bytes([level]), name=name, message=text,
                                   hardware_id=hw,
                                   values=[KeyValue(key=k, value=v) for k, v in values])
                  for level, name, text, hw, values in statuses]
    ours = cdr.encode_diagnostic_array(3_000_000_007, statuses)
    assert serialization.deserialize_message(ours, DiagnosticArray) == msg
    stamp, decoded = cdr.decode_diagnostic_array(serialization.serialize_message(msg))
    assert stamp == 3_000_000_007
    assert decoded == [(lv, nm, tx, hw, list(vs)) for lv, nm, tx, hw, vs in statuses]


def test_truncated_message_is_rejected():
    good = cdr.encode_float64_multi_array(np.arange(7.0))
    with pytest.raises(ValueError):
        cdr.decode_float64_multi_array(good[:-8])
