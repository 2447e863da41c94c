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

Beyond Eq 54 the JointController can weight its PID's output by the model's mass matrix, run
a disturbance observer matched to the sampled loop and learn tau_f's scale from it; CTC
(``ComputedTorque``) follows the reference that ``PassThrough`` hands on. Which of them a run
uses is core/control/laws.py's table.

Saturation at per-joint effort limits with conditional integration (anti-windup): the integral
does not grow while the output is saturated in the direction the error pushes it.
Everything takes dt explicitly and never reads a clock.
"""
from dataclasses import dataclass
import math

from numba import njit
import numpy as np

from exo_rmrctc.core.model import rigid_body
from exo_rmrctc.core.model.friction import friction_kernel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.discrete import filter_alpha
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.records import define
from exo_rmrctc.core.discrete import extrapolate

__all__ = ['Rates', 'ModelSample', 'ReferenceModel', 'JointController', 'ComputedTorque',
           'PassThrough',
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
    'weighted', 'kp', 'ki', 'kv', 'limit', 'span', 'fric_on', 't_brk', 't_c', 'w_brk', 'f',
    'integral', 'out', 'obs_gain', 'obs_delay', 'obs_state'),
    "What the kernels take of a JointController: its gains, limits, tau_f's friction and "
    "observer, its span (the time since the last state and the update gains over it: "
    "_SPAN_H and the rest), and its integral, output and observer arrays, which they update.")
# the rows of ControllerArgs.span: s since the last state, and the observer's, the velocity
# estimate's and the friction learning's update gains and high-pass factor over that time
_SPAN_H, _SPAN_OBS, _SPAN_VEL, _SPAN_ADAPT, _SPAN_HP = range(5)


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
        i_new = c.integral[j] + e * c.span[_SPAN_H]
        u = tau_m[j] + out[3, j] + c.kp[j] * e + c.ki[j] * i_new + c.kv[j] * e_dot
        _saturate(j, u, e, i_new, c.limit, c.integral, out)


@njit(cache=True)
def _general_controller_kernel(dt_since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c):
    """Eq 54's PID with an inertia-weighted output, a disturbance observer, or both (c: the
    JointController's ControllerArgs): the PID's command u (a torque, or with c.weighted an
    acceleration) less the observer's estimate, then tau_P = tau_M + tau_f + u (weighted:
    + M_hat u). Rows of c.out as in _joint_controller_kernel; a joint's integral holds while
    its torque saturates in the direction its error pushes."""
    out = c.out
    _model_motion_and_friction(dt_since_tick, mq, mqd, mqdd, c, out)
    n = mq.shape[0]
    u = np.empty(n)
    i_new = np.empty(n)
    for j in range(n):
        e = out[1, j] - q_p[j]
        i_new[j] = c.integral[j] + e * c.span[_SPAN_H]
        u[j] = c.kp[j] * e + c.ki[j] * i_new[j] + c.kv[j] * (out[2, j] - qd_p[j])
    if c.obs_gain > 0.0:
        _observe(qd_p, mass, u, c)
        if c.span[_SPAN_ADAPT] > 0.0 and c.fric_on:
            _adapt_friction(mass, c)
    for j in range(n):
        tau = tau_m[j] + out[3, j]
        if c.weighted:
            for k in range(n):
                tau += mass[j, k] * u[k]
        else:
            tau += u[j]
        _saturate(j, tau, out[1, j] - q_p[j], i_new[j], c.limit, c.integral, out)
    if c.obs_gain > 0.0:
        _remember_command(mass, tau_m, u, c)


# Rows of a JointController's observer state: the estimate, the previous velocity error, the
# filtered applied command, the model's velocity as the sensor sees it and its previous
# position, whether the observer has started, the friction feed-forward's learnt scale less 1,
# tau_f and the estimate as torque before and after the friction learning's high-pass, then
# the commands of the last periods, newest first.
(_DHAT, _X_PREV, _APPLIED, _MODEL_V, _MODEL_Q, _STARTED, _SCALE, _F_PREV, _F_HP, _W_PREV,
 _W_HP, _HISTORY) = range(12)
# the learnt friction scale stays within [0, _MOST_SCALE] of the friction model's torques
_MOST_SCALE = 3.0
# base periods: the longest span between two states that the controller's filters step over
# at once. A longer one is no stall of the host but a pause of the loop (a mode that does
# not track; the loops time out on gaps over the default 50 ms state timeout): it steps them
# over one period, as a first state would. The shortest, as the plant integrates it.
MAX_SPAN_PERIODS = 50
MIN_SPAN_PERIODS = 0.1
# Hz: the friction learning high-passes tau_f and the estimate here, far above the protocol's
# 0.25 Hz, so that the slow residuals of gravity and inertia, which follow the pose and the
# acceleration, do not pass for friction, and below the steps at each reversal, which are
# friction's (docs/results.md measures 0.5 and 3 Hz worse on the grid)
FRICTION_HIGHPASS_HZ = 1.0


@njit(cache=True)
def _observe(qd_p, mass, u, c):
    """The disturbance observer, in place on the PID's command u (rows 1-2 of c.out hold
    the model's motion now). r is what the plant did beyond what the model and the commands
    explain, r = Mo (x_k - x_k-1) / h - applied, with x the measured velocity error (plant
    - model) and Mo the identity for an inertia-weighted PID (u an acceleration), M_hat for
    Eq 54's (u a torque); the estimate is r through Q, a first-order low-pass of bandwidth
    c.obs_gain, and u becomes u - estimate.

    Matched to the sampled loop, or the loop it closes goes unstable (docs/gains.md): the
    command that acted over the last period was computed c.obs_delay periods before it, and
    with a sensor that estimates velocity from positions (c.span[_SPAN_VEL] > 0: a backward
    difference through a low-pass of that update gain) x is that estimate's, the model's
    velocity is taken through the same estimator, and the held commands go through the same
    filter, averaged over the two periods its backward difference spans."""
    s, out, h, a_v = c.obs_state, c.out, c.span[_SPAN_H], c.span[_SPAN_VEL]
    n, d = u.shape[0], c.obs_delay
    if s[_STARTED, 0] == 0.0:
        for j in range(n):
            s[_MODEL_V, j] = out[2, j]
            s[_MODEL_Q, j] = out[1, j]
            s[_X_PREV, j] = qd_p[j] - out[2, j]
        s[_STARTED, 0] = 1.0
    dx = np.empty(n)
    for j in range(n):
        if a_v > 0.0:
            s[_MODEL_V, j] += a_v * ((out[1, j] - s[_MODEL_Q, j]) / h - s[_MODEL_V, j])
            s[_MODEL_Q, j] = out[1, j]
            held = 0.5 * (s[_HISTORY + d, j] + s[_HISTORY + d + 1, j])
            s[_APPLIED, j] += a_v * (held - s[_APPLIED, j])
        else:
            s[_MODEL_V, j] = out[2, j]
            s[_APPLIED, j] = s[_HISTORY + d, j]
        x = qd_p[j] - s[_MODEL_V, j]
        dx[j] = (x - s[_X_PREV, j]) / h
        s[_X_PREV, j] = x
    for j in range(n):
        r = dx[j]
        if not c.weighted:
            r = 0.0
            for k in range(n):
                r += mass[j, k] * dx[k]
        s[_DHAT, j] += c.span[_SPAN_OBS] * (r - s[_APPLIED, j] - s[_DHAT, j])
        u[j] -= s[_DHAT, j]


@njit(cache=True)
def _adapt_friction(mass, c):
    """Learn each joint's friction scale from the observer's estimate and scale tau_f (row 3
    of c.out, the friction model at the model's velocity) by it. The estimate, as a torque,
    holds what the plant's friction differs from tau_f by, (s - s_hat) F, besides what is
    uncorrelated with F over a cycle; a normalised gradient step, s_hat -= rate w F / (F^2 +
    T_C^2), makes s_hat approach s with time constant 1 / rate periods where |F| >> T_C.
    The friction feed-forward then steps at each reversal by what the plant's friction does,
    which no feedback stable with the loop's delays can catch (docs/results.md)."""
    s, out, n = c.obs_state, c.out, c.out.shape[1]
    for j in range(n):
        w = s[_DHAT, j]
        if c.weighted:
            w = 0.0
            for k in range(n):
                w += mass[j, k] * s[_DHAT, k]
        f, t_c = out[3, j], c.t_c[j]
        s[_F_HP, j] = c.span[_SPAN_HP] * (s[_F_HP, j] + f - s[_F_PREV, j])
        s[_W_HP, j] = c.span[_SPAN_HP] * (s[_W_HP, j] + w - s[_W_PREV, j])
        s[_F_PREV, j] = f
        s[_W_PREV, j] = w
        fh, wh = s[_F_HP, j], s[_W_HP, j]
        if t_c > 0.0:
            scale = 1.0 + s[_SCALE, j] - c.span[_SPAN_ADAPT] * wh * fh / (fh * fh + t_c * t_c)
            s[_SCALE, j] = min(max(scale, 0.0), _MOST_SCALE) - 1.0
        out[3, j] = f * (1.0 + s[_SCALE, j])


@njit(cache=True)
def _remember_command(mass, tau_m, u, c):
    """Push this period's applied command onto the observer's history: u, or where a torque
    saturated, what the saturated torques amount to in u's units."""
    s, out, n = c.obs_state, c.out, u.shape[0]
    for i in range(s.shape[0] - 1, _HISTORY, -1):
        s[i] = s[i - 1]
    saturated = False
    for j in range(n):
        saturated = saturated or out[4, j] != 0.0
    if not saturated:
        s[_HISTORY] = u
        return
    beyond = np.empty(n)
    for j in range(n):
        beyond[j] = out[0, j] - tau_m[j] - out[3, j]
    s[_HISTORY] = _solve(mass, beyond) if c.weighted else beyond


@njit(cache=True)
def _solve(a, b):
    """x of a x = b for a small square a, by Gaussian elimination with partial pivoting
    (numba's np.linalg.solve needs SciPy's LAPACK, which is not a dependency)."""
    n = b.shape[0]
    m = a.copy()
    x = b.copy()
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(m[row, col]) > abs(m[pivot, col]):
                pivot = row
        if pivot != col:
            for k in range(n):
                m[col, k], m[pivot, k] = m[pivot, k], m[col, k]
            x[col], x[pivot] = x[pivot], x[col]
        for row in range(col + 1, n):
            f = m[row, col] / m[col, col]
            for k in range(col, n):
                m[row, k] -= f * m[col, k]
            x[row] -= f * x[col]
    for row in range(n - 1, -1, -1):
        acc = x[row]
        for k in range(row + 1, n):
            acc -= m[row, k] * x[k]
        x[row] = acc / m[row, row]
    return x


@njit(cache=True)
def controller_kernel(since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c):
    """One JointController step (c: its ControllerArgs), since_tick s after the model tick
    (mq, mqd, mqdd, tau_m and, for an inertia-weighted PID or the observer, its mass matrix)
    from the plant's q_p, qd_p. Rows of c.out as in _joint_controller_kernel."""
    if c.weighted or c.obs_gain > 0.0:
        _general_controller_kernel(since_tick, mq, mqd, mqdd, tau_m, mass, q_p, qd_p, c)
    else:
        _joint_controller_kernel(since_tick, mq, mqd, mqdd, tau_m, q_p, qd_p, c)


class JointController:
    """Loop 2: the fast PID of Eq 54 on (model - plant), with tau_M and tau_f feed-forward.

    kp, ki, kv : (7,) N m/rad, N m/(rad s), N m s/rad
    effort_limit : (7,) N m
    dt : s, the control period; a state that comes more or less than a period after the
        last one (a host that stalls or delays the loop) steps the integral, the observer
        and its velocity estimate over the time between them (step's t)
    friction : FrictionModel for tau_f, or None (MRCTC: no friction feed-forward)
    hold : use the model tick's values unchanged until the next tick instead of the model's
        own motion over the period (the alternative docs/results.md measures; not the default)
    inertia_weighted : the PID's output is an acceleration (gains 1/s^2, 1/s^3, 1/s) that
        the model tick's mass matrix turns into torque (samples must carry `mass`): the
        loop then sees about the same unit inertia at every pose (docs/results.md)
    observer_hz : > 0 adds a disturbance observer of this bandwidth (Hz): what the plant does
        beyond what the model and the commands explain, estimated from the measured velocity
        error (plant - model) and subtracted from the PID's command (for an inertia-weighted
        PID as an acceleration, else as a torque through M_hat); samples must carry `mass`.
        Not in Eq 54; docs/results.md measures it.
    observer_delay : periods between the state a command answers and the period it acts
        over, as the observer assumes (the nominal delay: docs/gains.md checks others).
    velocity_filter_hz : the sensor's velocity estimate, which the observer is matched to:
        0, velocities are measured exactly; else a backward difference of positions through a
        first-order low-pass of this cutoff (core.plants.sensors.Encoder).
    friction_adaptation_s : > 0, tau_f's scale is learnt from the observer's estimate with
        this time constant (s; needs the observer and friction): the plant's friction torques
        are known only to a factor, and its step at each reversal is what the feedback cannot
        catch.
    """

    def __init__(self, kp, ki, kv, effort_limit, dt, friction=None, hold=False,
                 inertia_weighted=False, observer_hz=0.0, observer_delay=1,
                 velocity_filter_hz=0.0, friction_adaptation_s=0.0):
        self.hold = bool(hold)
        self.inertia_weighted = bool(inertia_weighted)
        if not (math.isfinite(observer_hz) and observer_hz >= 0):
            raise ValueError(f'observer_hz must be >= 0 (observer_hz: {observer_hz})')
        if isinstance(observer_delay, bool) or int(observer_delay) != observer_delay \
                or observer_delay < 0:
            raise ValueError(f'observer_delay must be an integer >= 0 '
                             f'(observer_delay: {observer_delay})')
        if not (math.isfinite(velocity_filter_hz) and velocity_filter_hz >= 0):
            raise ValueError(f'velocity_filter_hz must be >= 0 '
                             f'(velocity_filter_hz: {velocity_filter_hz})')
        if not (math.isfinite(friction_adaptation_s) and friction_adaptation_s >= 0):
            raise ValueError(f'friction_adaptation_s must be >= 0 '
                             f'(friction_adaptation_s: {friction_adaptation_s})')
        if friction_adaptation_s > 0 and not (observer_hz > 0 and friction is not None):
            raise ValueError(f'friction_adaptation_s needs the observer and the friction '
                             f'feed-forward (friction_adaptation_s: {friction_adaptation_s}, '
                             f'observer_hz: {observer_hz}, friction: {friction})')
        self.observer_hz = float(observer_hz)
        self.observer_delay = int(observer_delay)
        self.friction_adaptation_s = float(friction_adaptation_s)
        self.velocity_filter_hz = float(velocity_filter_hz)
        self._obs_gain = 2.0 * math.pi * self.observer_hz
        # rows as _observe's state, the last ones the commands of observer_delay + 2 periods
        self.observer = np.zeros((_HISTORY + self.observer_delay + 2, N_JOINTS))
        self.kp, self.ki, self.kv = _gain('kp', kp), _gain('ki', ki), _gain('kv', kv)
        self.effort_limit = _gain('effort_limit', effort_limit)
        self.dt = float(dt)
        self.friction = friction
        self._fric = (friction.as_tuple() if isinstance(friction, FrictionModel)
                      else (np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.ones(N_JOINTS),
                            np.zeros(N_JOINTS)))
        self.out = np.zeros((5, N_JOINTS))
        self.integral = np.zeros(N_JOINTS)
        self.span = np.array(self._span_over(self.dt))
        self._nominal = self.span.copy()
        self._stretched = False
        self._t_last = None
        self._obs_alpha = float(self.span[_SPAN_OBS])
        self.velocity_alpha = float(self.span[_SPAN_VEL])
        t_brk, t_c, w_brk, f = self._fric
        # what controller_kernel takes, for compiled loops that step this controller without
        # a Python call; the arrays are this controller's, updated in place
        self.args = _new_controller_args(self.inertia_weighted, self.kp, self.ki, self.kv,
                                         self.effort_limit, self.span,
                                         self.friction is not None, t_brk, t_c, w_brk, f,
                                         self.integral, self.out, self._obs_gain,
                                         self.observer_delay, self.observer)

    def _span_over(self, h):
        """The span row for states h s apart (ControllerArgs.span)."""
        adapt = self.friction_adaptation_s
        return (h, 1.0 - math.exp(-self._obs_gain * h),
                filter_alpha(self.velocity_filter_hz, h) if self.velocity_filter_hz > 0
                else 0.0,
                h / adapt if adapt > 0 else 0.0,
                math.exp(-2.0 * math.pi * FRICTION_HIGHPASS_HZ * h))

    def _step_span(self, t):
        """Set the span for a state at t (s): the time since the last state, which a host
        that stalls or delays the loop makes longer or shorter than a period (the plant
        moved, and the integral, the observer and its velocity estimate must step, over that
        time); the period itself when the states come each period (to a millionth of it),
        after a reset, after a pause (a gap longer than MAX_SPAN_PERIODS), and for a caller
        whose t does not advance (one that does not time its states)."""
        last, self._t_last = self._t_last, t
        h = self.dt if last is None or t <= last else max(t - last, MIN_SPAN_PERIODS * self.dt)
        if abs(h - self.dt) <= 1e-6 * self.dt or h > MAX_SPAN_PERIODS * self.dt:
            if self._stretched:
                self.span[:] = self._nominal
                self._stretched = False
            return
        self.span[:] = self._span_over(h)
        self._stretched = True

    def reset(self):
        self.integral[:] = 0.0
        self.observer[:] = 0.0
        self._t_last = None
        self.span[:] = self._nominal
        self._stretched = False

    @property
    def needs_mass(self):
        """Whether each model sample must carry the model's mass matrix."""
        return self.inertia_weighted or self.observer_hz > 0

    @property
    def observer_alpha(self):
        """The observer filter's update gain per period, 1 - exp(-g dt)."""
        return self._obs_alpha

    @property
    def friction_scale(self):
        """The learnt scale of tau_f per joint (ones without adaptation)."""
        return 1.0 + self.observer[_SCALE]

    @property
    def disturbance_estimate(self):
        """The observer's latest estimate (7,): rad/s^2 for an inertia-weighted PID, else
        N m (zero without an observer)."""
        return self.observer[_DHAT]

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time gain change (validated), in place (the kernels hold the arrays); the
        integral state is kept."""
        for name, value in (('kp', kp), ('ki', ki), ('kv', kv)):
            if value is not None:
                getattr(self, name)[:] = _gain(name, value)

    def step(self, t, sample, q_p, qd_p):
        """Torque command (7,) N m at time t (s) from the latest model sample and plant state."""
        since_tick = 0.0 if self.hold else t - sample.t
        self._step_span(t)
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
    step() takes the reference as the model node hands it on (PassThrough): a sample of
    (q_d, qd_d, qdd_d), moved to the step's time with its acceleration.
    """

    def __init__(self, model, kp, kv, effort_limit):
        self.model = model
        self.kp, self.kv = _gain('kp', kp), _gain('kv', kv)
        self.effort_limit = _gain('effort_limit', effort_limit)
        self.tau = np.zeros(N_JOINTS)
        self.q_d, self.qd_d = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.needs_mass = False

    def reset(self):
        """CTC keeps no state between steps."""

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time gain change (validated), in place; CTC has no integral (ki ignored)."""
        for name, value in (('kp', kp), ('kv', kv)):
            if value is not None:
                getattr(self, name)[:] = _gain(name, value)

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


class PassThrough:
    """Loop 1 for CTC: no model, the reference itself handed on at each tick (tau_M zero), so
    that the joint controller computes CTC from it; the same interface as ReferenceModel."""

    include_coriolis = False
    with_mass = False

    def __init__(self, period):
        self.period = float(period)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.reset(np.zeros(N_JOINTS))

    def reset(self, q0, qd0=None, t0=0.0):
        self.q[:] = q0
        self.qd[:] = 0.0 if qd0 is None else qd0
        self.t0 = float(t0)
        self.ticks = 0

    def set_gains(self, kp=None, kv=None):
        """No gains: CTC's are the joint controller's."""

    @property
    def t(self):
        return self.t0 + self.ticks * self.period

    def step(self, q_d, qd_d, qdd_d):
        sample = ModelSample(self.t, np.array(q_d, dtype=float), np.array(qd_d, dtype=float),
                             np.array(qdd_d, dtype=float), np.zeros(N_JOINTS))
        self.q[:], self.qd[:] = extrapolate(sample.q, sample.qd, sample.qdd, self.period)
        self.ticks += 1
        return sample
