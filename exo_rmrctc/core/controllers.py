"""CTC, MRCTC and RMRCTC (paper Section 4) as small classes with explicit state.

RMRCTC splits into the two loops the node graph runs as separate processes:

* ``ReferenceModel`` (loop 1, slow, 100 Hz): the leg model driven by computed torque,
  ``a = qdd_d + Kv (qd_d - qd_M) + Kp (q_d - q_M)``, ``tau_M = M(q_M) a + G(q_M)`` (RMRCTC) or
  ``+ V(q_M, qd_M)`` (MRCTC). Because the model *is* ``M qdd + G = tau`` (or with V), its
  acceleration is exactly ``a``; it holds ``a`` over its period and integrates exactly
  (``q += qd h + a h^2 / 2``, ``qd += a h``).
* ``JointController`` (loop 2, fast, 1 kHz), Eq 54:
  ``tau_P = tau_M + K_I int(e) + K_P e + K_V e_dot + tau_f``, ``e = q_M - q_P``.
  Between slow ticks it evaluates the model's own motion over the period (the same constant
  acceleration), so the fast loop sees a signal that is continuous in position and velocity and
  lands exactly on the next tick's state: no sawtooth in ``e`` (docs/results.md measures the
  alternative, holding the tick's values). ``tau_M`` is held. ``tau_f = F_hat(qd_M)``: the
  friction model at the *model's* velocity, a feed-forward free of measurement noise.

Saturation at per-joint effort limits with conditional integration (anti-windup): the integral
does not grow while the output is saturated in the direction the error pushes it.
Everything takes dt explicitly and never reads a clock.
"""
from dataclasses import dataclass
import math

from numba import njit
import numpy as np

from exo_rmrctc.core import rigid_body
from exo_rmrctc.core.friction import friction_kernel
from exo_rmrctc.core.friction import FrictionModel
from exo_rmrctc.core.kinematics import N_JOINTS
from exo_rmrctc.core.records import define
from exo_rmrctc.core.timing import extrapolate

__all__ = ['Rates', 'ModelSample', 'ReferenceModel', 'JointController', 'ComputedTorque',
           'controller_kernel', 'model_tick_kernel', 'ModelArgs', 'ControllerArgs']

ModelArgs = define(globals(), 'ModelArgs', (
    'params', 'kp', 'kv', 'period', 'include_coriolis', 'with_mass', 'q', 'qd'),
    'What the kernels take of a ReferenceModel: its model, gains, period and options, and '
    'its state arrays, which model_tick_kernel advances.')


@njit(cache=True)
def _new_model_args(*fields):
    """A ModelArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return ModelArgs(*fields)
ControllerArgs = define(globals(), 'ControllerArgs', (
    'weighted', 'kp', 'ki', 'kv', 'limit', 'dt', 'fric_on', 't_brk', 't_c', 'w_brk', 'f',
    'integral', 'out', 'obs_gain', 'obs_alpha', 'obs_state'),
    "What the kernels take of a JointController: its gains, limits, tau_f's friction and "
    "observer, and its integral, output and observer arrays, which they update.")


@njit(cache=True)
def _new_controller_args(*fields):
    """A ControllerArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return ControllerArgs(*fields)


@dataclass(frozen=True)
class Rates:
    """One base period (s) and the model loop's integer ratio to it."""

    base_period: float = 0.001
    model_ratio: int = 10

    def __post_init__(self):
        if not (math.isfinite(self.base_period) and self.base_period > 0):
            raise ValueError(f'base_period must be > 0 (base_period: {self.base_period})')
        if isinstance(self.model_ratio, bool) or int(self.model_ratio) != self.model_ratio \
                or self.model_ratio < 1:
            raise ValueError(f'model_ratio must be an integer >= 1 '
                             f'(model_ratio: {self.model_ratio})')

    @property
    def model_period(self):
        return self.base_period * self.model_ratio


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


def _gain(name, value):
    g = np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (N_JOINTS,)))
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f'{name} must be 7 finite values >= 0 ({name}: {value})')
    return g.copy()


class ReferenceModel:
    """Loop 1: the reference model under computed torque, stepped once per model period.

    model : LowerLimbModel (the controller's own model of the leg)
    kp, kv : (7,) 1/s^2, 1/s
    period : s
    include_coriolis : False for RMRCTC (Eq 54's model), True for MRCTC
    with_mass : also hand M(q_M) to loop 2 (for an inertia-weighted PID)
    """

    def __init__(self, model, kp, kv, period, include_coriolis=False, with_mass=False):
        self.model = model
        self.kp, self.kv = _gain('kp', kp), _gain('kv', kv)
        self.period = float(period)
        self.include_coriolis = bool(include_coriolis)
        self.with_mass = bool(with_mass)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.args = _new_model_args(model.params, self.kp, self.kv, self.period,
                                    self.include_coriolis, self.with_mass, self.q, self.qd)
        self.reset(np.zeros(N_JOINTS))

    def reset(self, q0, qd0=None, t0=0.0):
        self.q[:] = q0
        self.qd[:] = 0.0 if qd0 is None else qd0
        self.t0 = float(t0)
        self.ticks = 0

    def set_gains(self, kp=None, kv=None):
        """Run-time gain change (validated), in place: the kernels hold the arrays."""
        if kp is not None:
            self.kp[:] = _gain('kp', kp)
        if kv is not None:
            self.kv[:] = _gain('kv', kv)

    @property
    def t(self):
        """Time of the next tick (s), as t0 + ticks * period (no accumulated rounding)."""
        return self.t0 + self.ticks * self.period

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


@njit(cache=True)
def _model_motion_and_friction(dt_since_tick, mq, mqd, mqdd, c, out):
    """Rows 1-3 of out: the model's own motion at dt_since_tick after its tick (constant
    acceleration) and tau_f at the model's velocity (zero without friction)."""
    n = mq.shape[0]
    for j in range(n):
        out[1, j], out[2, j] = extrapolate(mq[j], mqd[j], mqdd[j], dt_since_tick)
    slope = np.empty(n)
    if c.fric_on:
        friction_kernel(out[2], c.t_brk, c.t_c, c.w_brk, c.f, out[3], slope)
    else:
        for j in range(n):
            out[3, j] = 0.0


@njit(cache=True)
def _saturate(j, u, e, i_new, limit, integral, out):
    """Joint j's command u into rows 0 and 4 of out, clipped at its limit; the integral takes
    i_new unless the output saturates in the direction the error e pushes (anti-windup)."""
    out[4, j] = 0.0
    if u > limit[j]:
        out[0, j] = limit[j]
        out[4, j] = 1.0
        if e < 0.0:
            integral[j] = i_new
    elif u < -limit[j]:
        out[0, j] = -limit[j]
        out[4, j] = 1.0
        if e > 0.0:
            integral[j] = i_new
    else:
        out[0, j] = u
        integral[j] = i_new


@njit(cache=True)
def _joint_controller_kernel(dt_since_tick, mq, mqd, mqdd, tau_m, q_p, qd_p, c):
    """Eq 54 for all joints (c: the JointController's ControllerArgs). Rows of c.out: 0
    tau_P, 1 q_M(t), 2 qd_M(t), 3 tau_f, 4 saturated."""
    out = c.out
    _model_motion_and_friction(dt_since_tick, mq, mqd, mqdd, c, out)
    for j in range(mq.shape[0]):
        e = out[1, j] - q_p[j]
        e_dot = out[2, j] - qd_p[j]
        i_new = c.integral[j] + e * c.dt
        u = tau_m[j] + out[3, j] + c.kp[j] * e + c.ki[j] * i_new + c.kv[j] * e_dot
        _saturate(j, u, e, i_new, c.limit, c.integral, out)


@njit(cache=True)
def _weighted_controller_kernel(dt_since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c):
    """Eq 54 with the PID's output an acceleration through the model's mass matrix:
    tau_P = tau_M + tau_f + M_hat (K_P e + K_I int(e) + K_V e_dot). Rows of c.out as in
    _joint_controller_kernel; a joint's integral holds while its torque saturates in the
    direction its error pushes."""
    out = c.out
    _model_motion_and_friction(dt_since_tick, mq, mqd, mqdd, c, out)
    n = mq.shape[0]
    acc = np.empty(n)
    i_new = np.empty(n)
    for j in range(n):
        e = out[1, j] - q_p[j]
        i_new[j] = c.integral[j] + e * c.dt
        acc[j] = c.kp[j] * e + c.ki[j] * i_new[j] + c.kv[j] * (out[2, j] - qd_p[j])
    for j in range(n):
        u = tau_m[j] + out[3, j]
        for k in range(n):
            u += mass[j, k] * acc[k]
        _saturate(j, u, out[1, j] - q_p[j], i_new[j], c.limit, c.integral, out)


@njit(cache=True)
def _observer_kernel(mass, qd_p, tau_m, c):
    """The disturbance observer on c.out's command: w_hat = g M_hat x - z, x = qd_P -
    qd_M(t), z += alpha (g M_hat x + tau_c - z), with tau_c the command of the previous
    period beyond the feed-forward (tau_M + tau_f). The command becomes clip(tau - w_hat).
    Rows of c.obs_state: 0 z, 1 tau_c, 2 w_hat, 3 [0] whether z has started."""
    gain, alpha, state, limit, out = c.obs_gain, c.obs_alpha, c.obs_state, c.limit, c.out
    n = qd_p.shape[0]
    gx = np.empty(n)
    for j in range(n):
        s = 0.0
        for k in range(n):
            s += mass[j, k] * (qd_p[k] - out[2, k])
        gx[j] = gain * s
    if state[3, 0] == 0.0:
        for j in range(n):
            state[0, j] = gx[j] + state[1, j]
        state[3, 0] = 1.0
    for j in range(n):
        state[0, j] += alpha * (gx[j] + state[1, j] - state[0, j])
        state[2, j] = gx[j] - state[0, j]
        u = min(max(out[0, j] - state[2, j], -limit[j]), limit[j])
        out[4, j] = 1.0 if abs(u) >= limit[j] else 0.0
        out[0, j] = u
        state[1, j] = u - tau_m[j] - out[3, j]


@njit(cache=True)
def controller_kernel(since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c):
    """One JointController step (c: its ControllerArgs), since_tick s after the model tick
    (mq, mqd, mqdd, tau_m and, for an inertia-weighted PID or the observer, its mass matrix)
    from the plant's q_p, qd_p. Rows of c.out as in _joint_controller_kernel."""
    if c.weighted:
        _weighted_controller_kernel(since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c)
    else:
        _joint_controller_kernel(since_tick, mq, mqd, mqdd, tau_m, q_p, qd_p, c)
    if c.obs_gain > 0.0:
        _observer_kernel(mass, qd_p, tau_m, c)


class JointController:
    """Loop 2: the fast PID of Eq 54 on (model - plant), with tau_M and tau_f feed-forward.

    kp, ki, kv : (7,) N m/rad, N m/(rad s), N m s/rad
    effort_limit : (7,) N m
    dt : s, the control period
    friction : FrictionModel for tau_f, or None (MRCTC: no friction feed-forward)
    hold : use the model tick's values unchanged until the next tick instead of the model's
        own motion over the period (the alternative docs/results.md measures; not the default)
    inertia_weighted : the PID's output is an acceleration (gains 1/s^2, 1/s^3, 1/s) that
        the model tick's mass matrix turns into torque (samples must carry `mass`): the
        loop then sees about the same unit inertia at every pose (docs/results.md)
    observer_hz : > 0 adds a disturbance observer of this bandwidth g (Hz): the torque the
        plant takes beyond what the model explains, w = M_hat (qdd_P - qdd_M) - tau_c (tau_c
        the command beyond tau_M + tau_f), estimated without an acceleration as
        w_hat = Q(s) [M_hat s x] - Q(s) tau_c with x = qd_P - qd_M and Q = g / (s + g), and
        subtracted from the command. M_hat is the model tick's (samples must carry `mass`).
        Not in Eq 54; docs/results.md measures it and its limits.
    """

    def __init__(self, kp, ki, kv, effort_limit, dt, friction=None, hold=False,
                 inertia_weighted=False, observer_hz=0.0):
        self.hold = bool(hold)
        self.inertia_weighted = bool(inertia_weighted)
        if not (math.isfinite(observer_hz) and observer_hz >= 0):
            raise ValueError(f'observer_hz must be >= 0 (observer_hz: {observer_hz})')
        self.observer_hz = float(observer_hz)
        self._obs_gain = 2.0 * math.pi * self.observer_hz
        self._obs_alpha = 1.0 - math.exp(-self._obs_gain * float(dt))
        self.observer = np.zeros((4, N_JOINTS))     # rows as _observer_kernel's state
        self.kp, self.ki, self.kv = _gain('kp', kp), _gain('ki', ki), _gain('kv', kv)
        self.effort_limit = _gain('effort_limit', effort_limit)
        self.dt = float(dt)
        self.friction = friction
        self._fric = (friction.as_tuple() if isinstance(friction, FrictionModel)
                      else (np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.ones(N_JOINTS),
                            np.zeros(N_JOINTS)))
        self.out = np.zeros((5, N_JOINTS))
        self.integral = np.zeros(N_JOINTS)
        t_brk, t_c, w_brk, f = self._fric
        # what controller_kernel takes, for compiled loops that step this controller without
        # a Python call; the arrays are this controller's, updated in place
        self.args = _new_controller_args(self.inertia_weighted, self.kp, self.ki, self.kv,
                                         self.effort_limit, self.dt, self.friction is not None,
                                         t_brk, t_c, w_brk, f, self.integral, self.out,
                                         self._obs_gain, self._obs_alpha, self.observer)

    def reset(self):
        self.integral[:] = 0.0
        self.observer[:] = 0.0

    @property
    def needs_mass(self):
        """Whether each model sample must carry the model's mass matrix."""
        return self.inertia_weighted or self.observer_hz > 0

    @property
    def disturbance_estimate(self):
        """The observer's latest w_hat (7,) N m (zero without an observer)."""
        return self.observer[2]

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time gain change (validated), in place (the kernels hold the arrays); the
        integral state is kept."""
        for name, value in (('kp', kp), ('ki', ki), ('kv', kv)):
            if value is not None:
                getattr(self, name)[:] = _gain(name, value)

    def step(self, t, sample, q_p, qd_p):
        """Torque command (7,) N m at time t (s) from the latest model sample and plant state."""
        since_tick = 0.0 if self.hold else t - sample.t
        if self.needs_mass:
            if sample.mass is None:
                raise ValueError('an inertia-weighted PID or an observer needs the model mass '
                                 'matrix in each sample (mass: None)')
            controller_kernel(since_tick, sample.q, sample.qd, sample.qdd, sample.tau,
                              sample.mass, q_p, qd_p, self.args)
            return self.out[0]
        # Eq 54 alone: the plain kernel, whose dispatch costs less than the general one's
        _joint_controller_kernel(since_tick, sample.q, sample.qd, sample.qdd, sample.tau,
                                 q_p, qd_p, self.args)
        return self.out[0]

    @property
    def model_position(self):
        return self.out[1]

    @property
    def model_velocity(self):
        return self.out[2]

    @property
    def friction_feedforward(self):
        return self.out[3]


class ComputedTorque:
    """CTC on the plant (Section 4.1): tau = M(q) [qdd_d + Kv e_dot + Kp e] + V(q, qd) + G(q).

    model : LowerLimbModel (the controller's model); kp 1/s^2, kv 1/s; effort_limit N m.
    """

    def __init__(self, model, kp, kv, effort_limit):
        self.model = model
        self.kp, self.kv = _gain('kp', kp), _gain('kv', kv)
        self.effort_limit = _gain('effort_limit', effort_limit)
        self.tau = np.zeros(N_JOINTS)

    def step(self, q_d, qd_d, qdd_d, q, qd):
        u = qdd_d + self.kv * (qd_d - qd) + self.kp * (q_d - q)
        rigid_body.inverse_dynamics(self.model.params, q, qd, u, 1.0, self.tau)
        np.clip(self.tau, -self.effort_limit, self.effort_limit, out=self.tau)
        return self.tau
