"""/tf from the URDF: robot_state_publisher's transforms, bytes equal to an independent CDR
serializer's."""
import numpy as np
import pytest

from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.model.kinematics import position_limits
from exo_rmrctc.core.model.urdf import LINK_NAMES
from exo_rmrctc.io import cdr
from exo_rmrctc.io.tf import JointStateTf
from exo_rmrctc.io.tf import quaternion_from_matrix
from exo_rmrctc.io.tf import TransformTree


def random_pose(rng):
    return rng.uniform(*position_limits())


def _matrix(translation, quaternion):
    x, y, z, w = quaternion
    t = np.eye(4)
    t[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    t[:3, 3] = translation
    return t


def _chain(transforms):
    """Each child frame's pose in the root, composing parent -> child transforms."""
    poses = {}
    for _stamp, parent, child, translation, rotation in transforms:
        poses[child] = poses.get(parent, np.eye(4)) @ _matrix(translation, rotation)
    return poses


def test_quaternion_round_trip(rng):
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        np.testing.assert_allclose(quaternion_from_matrix(_matrix((0, 0, 0), q)[:3, :3]), q,
                                   atol=1e-12)


def test_transforms_are_the_model_kinematics(tall_model, rng):
    tree = TransformTree(tall_model.to_urdf())
    assert tree.joint_names == list(JOINT_NAMES)
    static = tree.static_transforms(5)
    assert [(s[1], s[2]) for s in static] == [('base_link', 'pelvis')]
    base = _chain(static)['pelvis']
    for _ in range(10):
        q = random_pose(rng)
        poses = _chain(static + tree.transforms(7, list(JOINT_NAMES), q))
        frames = tall_model.forward_kinematics(q)
        for i, link in enumerate(LINK_NAMES):
            np.testing.assert_allclose(poses[link], base @ frames[i + 1], atol=1e-10)
    # matched by name, whatever the order; joints not named are left out
    order = [6, 0, 3]
    part = tree.transforms(0, [JOINT_NAMES[i] for i in order], q[order])
    assert [t[2] for t in part] == [LINK_NAMES[0], LINK_NAMES[3], LINK_NAMES[6]]


def test_tf_rate_slots(paper_model):
    tf = JointStateTf(paper_model.to_urdf(), rate_hz=100.0)
    sent = [k for k in range(0, 50) if tf.message(k * 1_000_000 + 3, list(JOINT_NAMES),
                                                  np.zeros(7)) is not None]
    assert sent == [0, 10, 20, 30, 40]
    with pytest.raises(ValueError, match='rate_hz must be > 0'):
        JointStateTf(paper_model.to_urdf(), rate_hz=0.0)


def test_bad_description_is_refused():
    with pytest.raises(ValueError, match='robot description must be URDF XML'):
        TransformTree('not xml <')
    with pytest.raises(ValueError, match='must be a <robot>'):
        TransformTree('<sdf/>')


def test_tf_message_bytes_equal_rosbags_serializer(paper_model):
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    names = ('builtin_interfaces/msg/Time', 'std_msgs/msg/Header',
             'geometry_msgs/msg/Vector3', 'geometry_msgs/msg/Quaternion',
             'geometry_msgs/msg/Transform', 'geometry_msgs/msg/TransformStamped',
             'tf2_msgs/msg/TFMessage')
    time_, header, vector, quat, transform, stamped, message = (store.types[n] for n in names)
    tree = TransformTree(paper_model.to_urdf())
    ours = tree.static_transforms(1_500_000_123) + tree.transforms(
        1_500_000_123, list(JOINT_NAMES), np.linspace(-0.4, 0.4, 7))
    theirs = message(transforms=[
        stamped(header=header(stamp=time_(sec=s // 10**9, nanosec=s % 10**9), frame_id=p),
                child_frame_id=c,
                transform=transform(translation=vector(x=t[0], y=t[1], z=t[2]),
                                    rotation=quat(x=r[0], y=r[1], z=r[2], w=r[3])))
        for s, p, c, t, r in ours])
    data = cdr.encode_tf_message(ours)
    assert data == bytes(store.serialize_cdr(theirs, 'tf2_msgs/msg/TFMessage'))
    back = cdr.decode_tf_message(data)
    assert [(b[0], b[1], b[2]) for b in back] == [(o[0], o[1], o[2]) for o in ours]
    for b, o in zip(back, ours):
        np.testing.assert_array_equal(b[3], o[3])
        np.testing.assert_array_equal(b[4], o[4])


def test_string_bytes_equal_rclpy():
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    text = '<robot name="é"/>'
    assert cdr.encode_string(text) == serialize_message(String(data=text))
    assert cdr.decode_string(cdr.encode_string(text)) == text


def test_joint_state_tf_equals_the_tree(tall_model, rng):
    """The recorder's fast path gives the tree's transforms, in a message whose bytes an
    independent decoder reads."""
    tf = JointStateTf(tall_model.to_urdf(), rate_hz=100.0)
    names = list(JOINT_NAMES)[::-1]                     # any order: matched by name
    for k in range(5):
        q = random_pose(rng)
        data = tf.message((k + 1) * 10_000_000, names, q[::-1])
        ours = cdr.decode_tf_message(data)
        tree = tf.tree.transforms((k + 1) * 10_000_000, list(JOINT_NAMES), q)
        assert [o[:3] for o in ours] == [t[:3] for t in tree]
        for o, t in zip(ours, tree):
            np.testing.assert_allclose(o[3], t[3], atol=1e-15)
            np.testing.assert_allclose(_matrix(o[3], o[4]), _matrix(t[3], t[4]), atol=1e-12)
    assert tf.message(10**9, names[:6], q[:6]) is None          # a joint missing: no /tf
