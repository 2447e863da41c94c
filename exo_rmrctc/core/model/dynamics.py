"""Rigid-body dynamics of the 7-DOF leg: M(q) qdd + V(q, qd) + G(q) = tau (paper Eq 36).

Mass placement (docs/model.md): links 1, 2, 4 and 6 are the massless intermediate frames of the
hip, knee and ankle; the thigh is link 3 (frame at the knee), the shank link 5 (frame at the
ankle) and the foot link 7 (frame on the sole under the ankle). In those three frames
x is anteroposterior (thigh, shank) or vertical (foot), y mediolateral and z along the segment
(thigh, shank: upwards) or forwards (foot), so each inertia is diag(I_other, I_ml, I_long).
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

__all__ = ['LowerLimbModel', 'link_inertial_parameters']

_MASSIVE_LINKS = {'thigh': 2, 'shank': 4, 'foot': 6}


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
    return mass, com, inertia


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
        """Centre of mass of every link in the base frame, (7, 3) m (massless links too)."""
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
        friction, plugin and hardware_params."""
        return to_urdf(self, effort_limit, velocity_limit, **kw)


def _vec(x, name):
    v = np.ascontiguousarray(x, dtype=float)
    if v.shape != (N_JOINTS,):
        raise ValueError(f'{name} must have shape (7,) ({name}.shape: {v.shape})')
    return v
