"""Joint table, modified-DH kinematics (Craig) and ranges of motion of the left leg.

Table 2 of the paper, with Eq 22 read as Craig's modified-DH transform
``T = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)`` (the printed (1,4) entry
``alpha_{i-1}`` is the link length ``a_{i-1}``). Eqs 23-29 are not used: they contain typos.

Base frame 0 at the hip joint centre, pelvis fixed: x0 up, z0 forward, y0 = z0 x x0 pointing
medially (towards the body's midline) for this left leg. q = 0 is standing, leg vertical.
The last link length a_6 (Table 2's "a1") is the ankle-to-sole height A_g (Eq 15): frame 7
lies on the sole, under the ankle, and its z axis (pronation) points forward.

Units: rad, m.
"""
from dataclasses import dataclass
import math

import numpy as np

from exo_rmrctc.core.model.anthropometry import Subject

__all__ = ['JOINT_NAMES', 'JOINTS', 'Joint', 'DHTable', 'dh_table', 'forward_kinematics',
           'position_limits', 'anatomical_sign', 'mdh_transform', 'N_JOINTS', 'GRAVITY',
           'DEFAULT_EFFORT_LIMIT', 'DEFAULT_VELOCITY_LIMIT', 'STOP_MARGIN_DEG']

N_JOINTS = 7
GRAVITY = 9.80665
_HALF_PI = 0.5 * math.pi
# Actuator limits of the emulated exoskeleton (N m, rad/s); configurable per node.
DEFAULT_EFFORT_LIMIT = (150.0, 150.0, 60.0, 150.0, 40.0, 80.0, 40.0)
DEFAULT_VELOCITY_LIMIT = (6.0,) * 7
# deg: the joints' end stops stand this far beyond each range of motion (position_limits)
STOP_MARGIN_DEG = 5.0


@dataclass(frozen=True)
class Joint:
    """One joint: name, MDH constants and range of motion in anatomical terms (deg)."""

    name: str
    anatomy: str          # the anatomical direction a positive *anatomical* angle means
    alpha: float          # alpha_{i-1}, rad
    theta_offset: float   # theta_i = q_i + theta_offset, rad
    d_of: str             # which length d_i is ('' zero, 'thigh', 'shank')
    a_of: str             # which length a_{i-1} is ('' zero, 'ankle_height')
    sign: int             # +1 if positive q is the anatomical direction, -1 if it is opposite
    rom_positive_deg: float
    rom_negative_deg: float
    rom_source: str


# sign: established from the frames (docs/model.md, checked in test/core/model/test_kinematics.py).
JOINTS = (
    Joint('hip_abduction', 'abduction', 0.0, 0.0, '', '', +1, 45.0, 30.0,
          'paper 2.1: abduction 45, adduction 30'),
    Joint('hip_flexion', 'flexion', -_HALF_PI, -_HALF_PI, '', '', +1, 120.0, 30.0,
          'paper 2.1: flexion 120, extension 30'),
    Joint('hip_rotation', 'internal rotation', -_HALF_PI, 0.0, 'thigh', '', -1, 45.0, 45.0,
          'paper 2.1: internal 45, external 45'),
    Joint('knee_flexion', 'flexion', _HALF_PI, 0.0, '', '', -1, 135.0, 0.0,
          'paper 2.1: flexion 135, "limited extension" taken as 0'),
    Joint('knee_rotation', 'internal rotation', -_HALF_PI, 0.0, 'shank', '', -1, 30.0, 30.0,
          'not in the paper: 30 internal / 30 external assumed (typical tibial rotation)'),
    Joint('ankle_dorsiflexion', 'dorsiflexion', _HALF_PI, -_HALF_PI, '', '', +1, 20.0, 50.0,
          'paper 2.1: dorsiflexion 20, plantarflexion 50'),
    Joint('ankle_pronation', 'pronation', -_HALF_PI, 0.0, '', 'ankle_height', +1, 35.0, 15.0,
          'paper 2.1 pairs pronation with 35 and supination with 15 (anatomically, inversion '
          'goes with supination); the pairing of the paper is kept'),
)
JOINT_NAMES = tuple(j.name for j in JOINTS)


@dataclass(frozen=True)
class DHTable:
    """Numeric MDH constants for one subject: arrays of shape (7,), rad and m."""

    alpha: np.ndarray
    a: np.ndarray
    d: np.ndarray
    theta_offset: np.ndarray


def dh_table(subject: Subject) -> DHTable:
    """Table 2 filled in with the subject's lengths: d3 = -l_thigh, d5 = -l_shank, a6 = A_g."""
    lengths = {'': 0.0, 'thigh': subject.thigh.length, 'shank': subject.shank.length,
               'ankle_height': subject.ankle_height}
    sign_d = {'': 0.0, 'thigh': -1.0, 'shank': -1.0}
    return DHTable(alpha=np.array([j.alpha for j in JOINTS]),
                   a=np.array([lengths[j.a_of] for j in JOINTS]),
                   d=np.array([sign_d[j.d_of] * lengths[j.d_of] for j in JOINTS]),
                   theta_offset=np.array([j.theta_offset for j in JOINTS]))


def mdh_transform(alpha, a, theta, d):
    """Eq 22 (corrected): homogeneous transform (4, 4) of frame i in frame i-1."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0.0, 0.0, 0.0, 1.0]])


def forward_kinematics(dh: DHTable, q):
    """Frames 0..7 in the base frame.

    Parameters
    ----------
    dh : DHTable
    q : (7,) array_like, rad

    Returns
    -------
    (8, 4, 4) ndarray: element i is the pose of frame i (0 is the base, identity).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f'q must have shape (7,) (q.shape: {q.shape})')
    frames = np.empty((N_JOINTS + 1, 4, 4))
    frames[0] = np.eye(4)
    for i in range(N_JOINTS):
        frames[i + 1] = frames[i] @ mdh_transform(dh.alpha[i], dh.a[i],
                                                  q[i] + dh.theta_offset[i], dh.d[i])
    return frames


def anatomical_sign():
    """(7,) array of +1/-1: q_i = sign_i * (anatomical angle of joint i)."""
    return np.array([float(j.sign) for j in JOINTS])


def position_limits():
    """Joint position limits in q, rad: (lower (7,), upper (7,))."""
    lower, upper = [], []
    for j in JOINTS:
        pos, neg = math.radians(j.rom_positive_deg), math.radians(j.rom_negative_deg)
        lo, hi = (-neg, pos) if j.sign > 0 else (-pos, neg)
        lower.append(lo)
        upper.append(hi)
    return np.array(lower), np.array(upper)
