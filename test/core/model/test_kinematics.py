import numpy as np
import pytest

from exo_rmrctc.core.model.kinematics import anatomical_sign
from exo_rmrctc.core.model.kinematics import JOINTS
from exo_rmrctc.core.model.kinematics import position_limits

UP, MEDIAL, FORWARD = np.eye(3)   # frame 0: x up, y medial (left leg), z forward


def _pos(model, q, frame):
    return model.forward_kinematics(q)[frame][:3, 3]


def _anat(joint, deg):
    q = np.zeros(7)
    q[joint] = anatomical_sign()[joint] * np.radians(deg)
    return q


def test_standing_pose_is_vertical(paper_model):
    s = paper_model.subject
    np.testing.assert_allclose(_pos(paper_model, np.zeros(7), 3), -s.thigh.length * UP,
                               atol=1e-12)
    np.testing.assert_allclose(_pos(paper_model, np.zeros(7), 7),
                               -(s.thigh.length + s.shank.length + s.ankle_height) * UP,
                               atol=1e-12)


def test_foot_positions_by_hand(paper_model):
    s = paper_model.subject
    l1, l2, ag = s.thigh.length, s.shank.length, s.ankle_height
    # hip flexed 90 deg, knee straight: the leg points forward, the sole offset A_g too.
    np.testing.assert_allclose(_pos(paper_model, _anat(1, 90), 6), (l1 + l2) * FORWARD,
                               atol=1e-12)
    np.testing.assert_allclose(_pos(paper_model, _anat(1, 90), 7),
                               (l1 + l2 + ag) * FORWARD, atol=1e-12)
    # knee flexed 90 deg: the shank points backwards.
    np.testing.assert_allclose(_pos(paper_model, _anat(3, 90), 6), -l1 * UP - l2 * FORWARD,
                               atol=1e-12)
    # hip abducted 30 deg: the ankle swings laterally (away from the midline, -y0).
    expected = (l1 + l2) * (-np.cos(np.radians(30)) * UP - np.sin(np.radians(30)) * MEDIAL)
    np.testing.assert_allclose(_pos(paper_model, _anat(0, 30), 6), expected, atol=1e-12)
    # hip flexed 90 and knee flexed 90: the shank hangs straight down from the knee.
    q = _anat(1, 90) + _anat(3, 90)
    np.testing.assert_allclose(_pos(paper_model, q, 6), l1 * FORWARD - l2 * UP, atol=1e-12)


def test_anatomical_directions(paper_model):
    frames0 = paper_model.forward_kinematics(np.zeros(7))
    toe0 = frames0[7][:3, 2]      # foot long axis (forward)
    lateral0 = frames0[7][:3, 1]  # y7 points laterally at q = 0
    np.testing.assert_allclose(toe0, FORWARD, atol=1e-12)
    np.testing.assert_allclose(lateral0, -MEDIAL, atol=1e-12)
    for joint, check in [
        (2, lambda f: f[7][:3, 2] @ MEDIAL > 0),   # hip internal rotation: toes turn medially
        (4, lambda f: f[7][:3, 2] @ MEDIAL > 0),   # shank internal rotation: likewise
        (5, lambda f: f[7][:3, 2] @ UP > 0),       # dorsiflexion: toes rise
        (6, lambda f: f[7][:3, 1] @ UP > 0),       # pronation: the lateral edge rises
        (1, lambda f: f[3][:3, 3] @ FORWARD > 0),  # hip flexion: knee forward
        (3, lambda f: f[6][:3, 3] @ FORWARD < 0),  # knee flexion: ankle backward
        (0, lambda f: f[3][:3, 3] @ MEDIAL < 0),   # abduction: knee lateral
    ]:
        assert check(paper_model.forward_kinematics(_anat(joint, 10))), JOINTS[joint].name


def test_position_limits_follow_the_signs():
    lower, upper = position_limits()
    assert np.all(lower < upper)
    knee = 3
    assert np.degrees(lower[knee]) == pytest.approx(-135)   # flexion is negative q4
    assert np.degrees(upper[knee]) == pytest.approx(0)
    assert np.degrees(upper[1]) == pytest.approx(120)        # hip flexion is positive q2
    for j in JOINTS:
        assert j.rom_source


def test_fk_rejects_bad_shape(paper_model):
    with pytest.raises(ValueError, match='q'):
        paper_model.forward_kinematics(np.zeros(6))
