"""Loop 1 of RMRCTC and MRCTC (paper Section 4): the reference model, stepped once per model
period, and for CTC the reference itself handed on.

``ReferenceModel`` is the leg model driven by computed torque,
``a = qdd_d + Kv (qd_d - qd_M) + Kp (q_d - q_M)``, ``tau_M = M(q_M) a + G(q_M)`` (RMRCTC) or
``+ V(q_M, qd_M)`` (MRCTC). Because the model *is* ``M qdd + G = tau`` (or with V), its
acceleration is exactly ``a``; it holds ``a`` over its period and integrates exactly
(``q += qd h + a h^2 / 2``, ``qd += a h``). Each tick is a ModelSample, what loop 2 (a joint
law, core/control/law.py) follows until the next one.
"""
from dataclasses import dataclass

from numba import njit
import numpy as np

from exo_rmrctc.core.control.law import gain_array
from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.records import define

__all__ = ['ModelSample', 'ReferenceModel', 'PassThrough', 'model_tick_kernel', 'ModelArgs']

ModelArgs = define(globals(), 'ModelArgs', (
    'params', 'kp', 'kv', 'period', 'include_coriolis', 'with_mass', 'q', 'qd'),
    'What the kernels take of a ReferenceModel: its model, gains, period and options, and '
    'its state arrays, which model_tick_kernel advances.')


@njit(cache=True)
def _new_model_args(*fields):
    """A ModelArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return ModelArgs(*fields)


@dataclass
class ModelSample:
    """What loop 1 hands loop 2 at each tick: time (s), q, qd, qdd (rad...), tau_M (N m), and
    with an inertia-weighted PID the model's mass matrix M(q_M) (7, 7) kg m^2."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    mass: np.ndarray = None


class _Ticks:
    """What both loop-1 objects keep: the state (q, qd) (7,) rad, rad/s the next tick starts
    from, and the ticks' clock, t0 + ticks * period (s; no accumulated rounding)."""

    def __init__(self, period):
        self.period = float(period)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.reset(np.zeros(N_JOINTS))

    def reset(self, q0, qd0=None, t0=0.0):
        self.q[:] = q0
        self.qd[:] = 0.0 if qd0 is None else qd0
        self.t0 = float(t0)
        self.ticks = 0

    @property
    def t(self):
        """Time of the next tick (s)."""
        return self.t0 + self.ticks * self.period


class ReferenceModel(_Ticks):
    """Loop 1: the reference model under computed torque, stepped once per model period.

    model : LowerLimbModel (the controller's own model of the leg)
    kp, kv : (7,) 1/s^2, 1/s
    period : s
    include_coriolis : False for RMRCTC (Eq 54's model), True for MRCTC
    with_mass : also hand M(q_M) to loop 2 (for an inertia-weighted PID)
    """

    def __init__(self, model, kp, kv, period, include_coriolis=False, with_mass=False):
        super().__init__(period)
        self.model = model
        self.kp, self.kv = gain_array('kp', kp), gain_array('kv', kv)
        self.include_coriolis = bool(include_coriolis)
        self.with_mass = bool(with_mass)
        self.args = _new_model_args(model.params, self.kp, self.kv, self.period,
                                    self.include_coriolis, self.with_mass, self.q, self.qd)

    def set_gains(self, kp=None, kv=None):
        """Run-time gain change (validated), in place: the kernels hold the arrays."""
        if kp is not None:
            self.kp[:] = gain_array('kp', kp)
        if kv is not None:
            self.kv[:] = gain_array('kv', kv)

    def step(self, q_d, qd_d, qdd_d):
        """Advance one period from the reference at the current tick; returns the tick's sample."""
        sample = ModelSample(self.t, self.q.copy(), self.qd.copy(), np.empty(N_JOINTS),
                             np.empty(N_JOINTS),
                             np.empty((N_JOINTS, N_JOINTS)) if self.with_mass else None)
        model_tick_kernel(np.asarray(q_d, dtype=float), np.asarray(qd_d, dtype=float),
                          np.asarray(qdd_d, dtype=float), self.args, sample.qdd, sample.tau,
                          _NO_MASS if sample.mass is None else sample.mass)
        self.ticks += 1
        return sample


_NO_MASS = np.zeros((N_JOINTS, N_JOINTS))


@njit(cache=True)
def model_tick_kernel(q_d, qd_d, qdd_d, m, a, tau, mass):
    """One ReferenceModel tick (m: its ModelArgs): its acceleration a and torque tau_M (and
    M(q_M) into mass if with_mass) at the state (q, qd), which then advances exactly over
    its period under the held a."""
    q, qd, kp, kv, h = m.q, m.qd, m.kp, m.kv, m.period
    n = q.shape[0]
    for j in range(n):
        a[j] = qdd_d[j] + kv[j] * (qd_d[j] - qd[j]) + kp[j] * (q_d[j] - q[j])
    # Newton-Euler with qd = 0 gives M a + G exactly; with qd it adds V.
    qd_for_v = qd.copy() if m.include_coriolis else np.zeros(n)
    rigid_body.inverse_dynamics(m.params, q, qd_for_v, a, 1.0, tau)
    if m.with_mass:
        rigid_body.mass_matrix(m.params, q, mass)
    for j in range(n):
        q[j] = q[j] + qd[j] * h + 0.5 * a[j] * h * h
        qd[j] = qd[j] + a[j] * h


class PassThrough(_Ticks):
    """Loop 1 for CTC: no model, the reference itself handed on at each tick (tau_M zero), so
    that the joint controller computes CTC from it; the same interface as ReferenceModel."""

    include_coriolis = False
    with_mass = False

    def set_gains(self, kp=None, kv=None):
        """No gains: CTC's are the joint controller's."""

    def step(self, q_d, qd_d, qdd_d):
        sample = ModelSample(self.t, np.array(q_d, dtype=float), np.array(qd_d, dtype=float),
                             np.array(qdd_d, dtype=float), np.zeros(N_JOINTS))
        self.q[:], self.qd[:] = extrapolate(sample.q, sample.qd, sample.qdd, self.period)
        self.ticks += 1
        return sample
