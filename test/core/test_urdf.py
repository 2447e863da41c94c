import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import random_pose
from exo_rmrctc.core.kinematics import JOINT_NAMES
from exo_rmrctc.core.kinematics import position_limits
from exo_rmrctc.core.urdf import LINK_NAMES


def _floats(text):
    return np.array([float(v) for v in text.split()])


def _rot_rpy(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _urdf_fk(root, q):
    """Chain the URDF's joint origins and z-axis rotations, as a URDF consumer would."""
    poses = []
    pose = np.eye(4)
    for i, joint in enumerate(root.findall('joint')):
        origin = joint.find('origin')
        t = np.eye(4)
        t[:3, :3] = _rot_rpy(*_floats(origin.get('rpy')))
        t[:3, 3] = _floats(origin.get('xyz'))
        rz = np.eye(4)
        rz[:3, :3] = _rot_rpy(0, 0, q[i])
        pose = pose @ t @ rz
        poses.append(pose)
    return poses


def test_urdf_parses_and_matches_the_model(tall_model, rng):
    root = ET.fromstring(tall_model.to_urdf())
    assert root.tag == 'robot'
    joints = root.findall('joint')
    assert [j.get('name') for j in joints] == list(JOINT_NAMES)
    assert [j.find('child').get('link') for j in joints] == list(LINK_NAMES)
    lower, upper = position_limits()
    for i, joint in enumerate(joints):
        assert joint.get('type') == 'revolute'
        limit = joint.find('limit')
        assert float(limit.get('lower')) == pytest.approx(lower[i], rel=1e-11)
        assert float(limit.get('upper')) == pytest.approx(upper[i], rel=1e-11)
    links = {link.get('name'): link for link in root.findall('link')}
    for i, name in enumerate(LINK_NAMES):
        inertial = links[name].find('inertial')
        if tall_model.mass[i] == 0.0:
            assert inertial is None
            continue
        mass = float(inertial.find('mass').get('value'))
        assert mass == pytest.approx(tall_model.mass[i], rel=1e-11)
        np.testing.assert_allclose(_floats(inertial.find('origin').get('xyz')),
                                   tall_model.com[i], atol=1e-11)
        it = inertial.find('inertia')
        tensor = np.array([[it.get('ixx'), it.get('ixy'), it.get('ixz')],
                           [it.get('ixy'), it.get('iyy'), it.get('iyz')],
                           [it.get('ixz'), it.get('iyz'), it.get('izz')]], dtype=float)
        np.testing.assert_allclose(tensor, tall_model.inertia[i], atol=1e-13)
    for _ in range(10):
        q = random_pose(rng)
        frames = tall_model.forward_kinematics(q)
        for i, pose in enumerate(_urdf_fk(root, q)):
            np.testing.assert_allclose(pose, frames[i + 1], atol=1e-10)
