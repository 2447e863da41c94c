"""Rigid-body dynamics of the 7-DOF leg: M(q) qdd + V(q, qd) + G(q) = tau (paper Eq 36).

Mass placement (docs/model.md): links 1, 2, 4 and 6 are the intermediate frames of the hip,
knee and ankle; the thigh is link 3 (frame at the knee), the shank link 5 (frame at the ankle)
and the foot link 7 (frame on the sole under the ankle). In those three frames x is
anteroposterior (thigh, shank) or vertical (foot), y mediolateral and z along the segment
(thigh, shank: upwards) or forwards (foot), so each inertia is diag(I_other, I_ml, I_long).

Each intermediate link carries a bead, BEAD_MASS at its joint centre with the isotropic
BEAD_INERTIA, because URDF consumers refuse moving links without mass: MuJoCo's compiler stops
("mass and inertia of moving bodies must be larger than mjMINVAL") and sdformat's URDF
conversion (parser_urdf.cc, what Gazebo loads) drops such a link with its parent joint and
everything below it. The bead's mass is taken out of a segment at the same point: the hip and
the knee centres are fixed in the thigh, the ankle centre in the shank, and each centre is
fixed in the intermediate link too, so a point mass there moves identically on either link and
the move changes neither the leg's mass nor M(q) or G(q). What remains is the beads' own
rotational inertia, which M(q) includes: 1e-8 kg m^2, about 1e-6 of the smallest diagonal
entry it touches (test/core/model/test_dynamics.py).
"""
import numpy as np

from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.anthropometry import Subject
from exo_rmrctc.core.model.kinematics import DEFAULT_EFFORT_LIMIT
from exo_rmrctc.core.model.kinematics import DEFAULT_VELOCITY_LIMIT
from exo_rmrctc.core.model.kinematics import dh_table
from exo_rmrctc.core.model.kinematics import forward_kinematics
from exo_rmrctc.core.model.kinematics import GRAVITY
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.model.urdf import to_urdf

__all__ = ['LowerLimbModel', 'link_inertial_parameters', 'BEAD_MASS', 'BEAD_INERTIA']

_MASSIVE_LINKS = {'thigh': 2, 'shank': 4, 'foot': 6}
BEAD_MASS = 1e-3        # kg, on each intermediate link
BEAD_INERTIA = 1e-8     # kg m^2, about every axis through the bead (a 1 g bead, 3 mm in radius)
# intermediate link: (the segment its bead's mass comes out of, the joint centre in that
# segment's frame: 'length' is (0, 0, segment length), 'origin' the frame's origin)
BEADS = {0: ('thigh', 'length'), 1: ('thigh', 'length'), 3: ('thigh', 'origin'),
         5: ('shank', 'origin')}


def link_inertial_parameters(subject: Subject):
    """Mass (7,), CoM in link frame (7, 3) and inertia about the CoM in link frame (7, 3, 3)."""
    mass = np.zeros(N_JOINTS)
    com = np.zeros((N_JOINTS, 3))
    inertia = np.zeros((N_JOINTS, 3, 3))
    placements = {
        # thigh: frame 3 at the knee, hip at +l_thigh along z3.
        'thigh': (0.0, 0.0, subject.thigh.length - subject.thigh.com),
        # shank: frame 5 at the ankle, knee at +l_shank along z5.
        'shank': (0.0, 0.0, subject.shank.length - subject.shank.com),
        # foot: frame 7 on the sole, ankle at -A_g along x7 (x7 points down); CoM at ankle
        # level, F_cm forward of the ankle along the foot's long axis z7.
        'foot': (-subject.ankle_height, 0.0, subject.foot.com),
    }
    for name, link in _MASSIVE_LINKS.items():
        seg = getattr(subject, name)
        i_long, i_ml, i_other = seg.inertia
        mass[link] = seg.mass
        com[link] = placements[name]
        inertia[link] = np.diag([i_other, i_ml, i_long])
    for link, (name, where) in BEADS.items():
        segment = _MASSIVE_LINKS[name]
        point = np.array([0.0, 0.0, getattr(subject, name).length if where == 'length' else 0.0])
        mass[segment], com[segment], inertia[segment] = _without_point_mass(
            mass[segment], com[segment], inertia[segment], BEAD_MASS, point)
        mass[link] = BEAD_MASS
        inertia[link] = BEAD_INERTIA * np.eye(3)   # com: the link's origin, the joint centre
    return mass, com, inertia


def _without_point_mass(mass, com, inertia, m, point):
    """A body (mass kg, com (3,) m, inertia (3, 3) kg m^2 about com) less a point mass m at
    point (3,): its mass, centre of mass and inertia about that centre."""
    rest = mass - m
    new_com = (mass * com - m * point) / rest

    def about(offset):     # a unit point mass's inertia about a point `offset` away
        return offset @ offset * np.eye(3) - np.outer(offset, offset)
    new_inertia = inertia + mass * about(com - new_com) - m * about(point - new_com)
    return rest, new_com, new_inertia


class LowerLimbModel:
    """Dynamics of one subject's leg. All methods take and return SI arrays.

    Parameters
    ----------
    subject : Subject
    gravity : float, m/s^2, magnitude of gravity along -x0 (0 switches gravity off)
    """

    def __init__(self, subject: Subject, gravity=GRAVITY):
        self.subject = subject
        self.dh = dh_table(subject)
        self.mass, self.com, self.inertia = link_inertial_parameters(subject)
        self.gravity_vector = np.array([-float(gravity), 0.0, 0.0])
        self.params = (self.dh.alpha, self.dh.a, self.dh.d, self.dh.theta_offset,
                       self.mass, self.com, self.inertia, self.gravity_vector)

    n = N_JOINTS

    def mass_matrix(self, q):
        """M(q): q (7,) rad -> (7, 7) kg m^2, symmetric positive definite."""
        out = np.empty((N_JOINTS, N_JOINTS))
        rigid_body.mass_matrix(self.params, _vec(q, 'q'), out)
        return out

    def coriolis(self, q, qd):
        """V(q, qd): Coriolis and centrifugal torques (7,), N m."""
        tau = np.empty(N_JOINTS)
        rigid_body.inverse_dynamics(self.params, _vec(q, 'q'), _vec(qd, 'qd'),
                                    np.zeros(N_JOINTS), 0.0, tau)
        return tau

    def gravity(self, q):
        """G(q): gravity torques (7,), N m."""
        tau = np.empty(N_JOINTS)
        rigid_body.inverse_dynamics(self.params, _vec(q, 'q'), np.zeros(N_JOINTS),
                                    np.zeros(N_JOINTS), 1.0, tau)
        return tau

    def inverse_dynamics(self, q, qd, qdd):
        """tau = M qdd + V + G, (7,) N m."""
        tau = np.empty(N_JOINTS)
        rigid_body.inverse_dynamics(self.params, _vec(q, 'q'), _vec(qd, 'qd'),
                                    _vec(qdd, 'qdd'), 1.0, tau)
        return tau

    def forward_dynamics(self, q, qd, tau):
        """qdd = M^-1 (tau - V - G), (7,) rad/s^2."""
        qdd = np.empty(N_JOINTS)
        rigid_body.forward_dynamics(self.params, _vec(q, 'q'), _vec(qd, 'qd'),
                                    _vec(tau, 'tau'), qdd)
        return qdd

    def forward_kinematics(self, q):
        """Frames 0..7 in the base frame, (8, 4, 4)."""
        return forward_kinematics(self.dh, q)

    def com_positions(self, q):
        """Centre of mass of every link in the base frame, (7, 3) m."""
        out = np.empty((N_JOINTS, 3))
        rigid_body.com_positions(self.params, _vec(q, 'q'), out)
        return out

    def kinetic_energy(self, q, qd):
        """0.5 qd^T M qd, J."""
        qd = _vec(qd, 'qd')
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q):
        """-sum m_i g . p_ci (paper Eq 33 with u_ref = 0 at the hip), J."""
        return -float(self.mass @ (self.com_positions(q) @ self.gravity_vector))

    def total_mass(self):
        return float(self.mass.sum())

    def to_urdf(self, effort_limit=DEFAULT_EFFORT_LIMIT, velocity_limit=DEFAULT_VELOCITY_LIMIT,
                **kw):
        """URDF text of this leg (same frames, masses, CoMs and inertias); kw: urdf.to_urdf's
        friction and ros2_control (a urdf.Ros2Control)."""
        return to_urdf(self, effort_limit, velocity_limit, **kw)


def _vec(x, name):
    v = np.ascontiguousarray(x, dtype=float)
    if v.shape != (N_JOINTS,):
        raise ValueError(f'{name} must have shape (7,) ({name}.shape: {v.shape})')
    return v
