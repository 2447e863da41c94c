"""CTC (paper Section 4.1) as a joint law: computed torque on the plant's own state, toward the
reference that the model node hands on (core/control/reference.PassThrough)."""
import numpy as np

from exo_rmrctc.core.control.law import gain_array
from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.tuning.sampled import ComputedTorqueLoop

__all__ = ['ComputedTorque']


class ComputedTorque:
    """CTC on the plant (Section 4.1): tau = M(q) [qdd_d + Kv e_dot + Kp e] + V(q, qd) + G(q).

    model : LowerLimbModel (the controller's model); kp 1/s^2, kv 1/s; effort_limit N m.
    step() takes the reference as the model node hands it on (PassThrough): a sample of
    (q_d, qd_d, qdd_d), moved to the step's time with its acceleration.
    """

    needs_mass = False
    kernel_args = None       # stepped from Python: no compiled loop runs CTC
    hold = False             # no model between ticks to hold

    def __init__(self, model, kp, kv, effort_limit):
        self.model = model
        self.kp, self.kv = gain_array('kp', kp), gain_array('kv', kv)
        self.effort_limit = gain_array('effort_limit', effort_limit)
        self.tau = np.zeros(N_JOINTS)
        self.q_d, self.qd_d = np.zeros(N_JOINTS), np.zeros(N_JOINTS)

    @classmethod
    def build(cls, row, p, friction, model):
        """CTC on the controller's model with the row's gains from the joint_controller
        parameters p (CTC has no friction feed-forward: friction is not used)."""
        kp, _ki, kv = row.pid_gains(p)
        return cls(model, kp, kv, p['effort_limit'])

    @classmethod
    def needs_mass_for(cls, row):
        return False

    @classmethod
    def sampled_loop(cls, row, p):
        """After exact linearisation, the PD on a unit double integrator per joint."""
        kp, _ki, kv = row.pid_gains(p)
        return ComputedTorqueLoop(kp, kv, row.gains)

    def figures(self):
        return {}

    def reset(self):
        """CTC keeps no state between steps."""

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time gain change (validated), in place; CTC has no integral (ki ignored)."""
        for name, value in (('kp', kp), ('kv', kv)):
            if value is not None:
                getattr(self, name)[:] = gain_array(name, value)

    def step(self, t, sample, q, qd):
        """Torque (7,) N m at time t (s) on the plant's q, qd toward the reference sample."""
        dt = t - sample.t
        self.q_d[:], self.qd_d[:] = extrapolate(sample.q, sample.qd, sample.qdd, dt)
        u = sample.qdd + self.kv * (self.qd_d - qd) + self.kp * (self.q_d - q)
        rigid_body.inverse_dynamics(self.model.params, q, qd, u, 1.0, self.tau)
        np.clip(self.tau, -self.effort_limit, self.effort_limit, out=self.tau)
        return self.tau

    @property
    def model_position(self):
        """The reference position at the last step (what CTC follows)."""
        return self.q_d

    @property
    def model_velocity(self):
        return self.qd_d
