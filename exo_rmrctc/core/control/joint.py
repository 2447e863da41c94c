"""Loop 2 of RMRCTC and MRCTC (paper Section 4): the fast joint law on (model - plant).

``JointController`` is Eq 54:
``tau_P = tau_M + K_I int(e) + K_P e + K_V e_dot + tau_f``, ``e = q_M - q_P``.
Between slow ticks it evaluates the model's own motion over the period (the same constant
acceleration), so the fast loop sees a signal that is continuous in position and velocity and
lands exactly on the next tick's state: no sawtooth in ``e`` (docs/results.md measures the
alternative, holding the tick's values). ``tau_M`` is held. ``tau_f = F_hat(qd_M)``: the
friction model at the *model's* velocity, a feed-forward free of measurement noise.

Beyond Eq 54 it can weight its PID's output by the model's mass matrix, and run the
disturbance observer of core/control/observer.py with the friction learning; the rows of
core/control/laws.py choose which. Saturation at per-joint effort limits with conditional
integration (anti-windup): the integral does not grow while the output is saturated in the
direction the error pushes it. Everything takes dt explicitly and never reads a clock.
"""
import math

from numba import njit
import numpy as np

from exo_rmrctc.core.control.law import gain_array
from exo_rmrctc.core.control.observer import adapt_friction
from exo_rmrctc.core.control.observer import DHAT
from exo_rmrctc.core.control.observer import FRICTION_HIGHPASS_HZ
from exo_rmrctc.core.control.observer import observe
from exo_rmrctc.core.control.observer import observer_rows
from exo_rmrctc.core.control.observer import remember_command
from exo_rmrctc.core.control.observer import SCALE
from exo_rmrctc.core.control.observer import SPAN_ADAPT
from exo_rmrctc.core.control.observer import SPAN_H
from exo_rmrctc.core.control.observer import SPAN_OBS
from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.discrete import velocity_cutoffs
from exo_rmrctc.core.discrete import velocity_gains
from exo_rmrctc.core.model.friction import friction_kernel
from exo_rmrctc.core.model.friction import FrictionModel
from exo_rmrctc.core.model.kinematics import N_JOINTS
from exo_rmrctc.core.records import define
from exo_rmrctc.core.tuning.sampled import ObserverLoop
from exo_rmrctc.core.tuning.sampled import PidLoop

__all__ = ['JointController', 'controller_kernel', 'ControllerArgs', 'MAX_SPAN_PERIODS']

ControllerArgs = define(globals(), 'ControllerArgs', (
    'weighted', 'kp', 'ki', 'kv', 'limit', 'span', 'vel_alpha', 'fric_on', 't_brk', 't_c',
    'w_brk', 'f', 'integral', 'out', 'obs_gain', 'obs_delay', 'obs_order', 'obs_state'),
    "What the kernels take of a JointController: its gains, limits, tau_f's friction and "
    "observer, its span (the time since the last state and the update gains over it: "
    "observer.SPAN_H and the rest; vel_alpha, the sensor's velocity filter gains per joint "
    "over it), and its integral, output and observer arrays, which they update.")


@njit(cache=True)
def _new_controller_args(*fields):
    """A ControllerArgs, built in compiled code: numba's cache keeps this constructor, where the
    record's own would compile again in every process."""
    return ControllerArgs(*fields)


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
        i_new = c.integral[j] + e * c.span[SPAN_H]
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
        i_new[j] = c.integral[j] + e * c.span[SPAN_H]
        u[j] = c.kp[j] * e + c.ki[j] * i_new[j] + c.kv[j] * (out[2, j] - qd_p[j])
    if c.obs_gain > 0.0:
        observe(qd_p, mass, u, c)
        if c.span[SPAN_ADAPT] > 0.0 and c.fric_on:
            adapt_friction(mass, c)
    for j in range(n):
        tau = tau_m[j] + out[3, j]
        if c.weighted:
            for k in range(n):
                tau += mass[j, k] * u[k]
        else:
            tau += u[j]
        _saturate(j, tau, out[1, j] - q_p[j], i_new[j], c.limit, c.integral, out)
    if c.obs_gain > 0.0:
        remember_command(mass, tau_m, u, c)


# base periods: the longest span between two states that the controller's filters step over
# at once. A longer one is no stall of the host but a pause of the loop (a mode that does
# not track; the loops time out on gaps longer than their state timeout, which is this many
# periods by default, core/param_tables.py): it steps them over one period, as a first
# state would. The shortest, as the plant integrates it.
MAX_SPAN_PERIODS = 50
MIN_SPAN_PERIODS = 0.1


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
    observer_order : the order of the observer's Q filter, 1 or 2 (first-order low-passes of
        observer_hz in series: the second falls twice as fast above the bandwidth, where the
        estimate is mostly the encoder's quantization; core/tuning/noise.py).
    velocity_filter_hz : Hz, one for every joint or one per joint: the sensor's velocity
        estimate, which the observer is matched to: 0, velocities are measured exactly; else
        a backward difference of positions through a first-order low-pass of this cutoff
        (core.plants.sensors.Encoder).
    friction_adaptation_s : > 0, tau_f's scale is learnt from the observer's estimate with
        this time constant (s; needs the observer and friction): the plant's friction torques
        are known only to a factor, and its step at each reversal is what the feedback cannot
        catch.
    """

    def __init__(self, kp, ki, kv, effort_limit, dt, friction=None, hold=False,
                 inertia_weighted=False, observer_hz=0.0, observer_delay=1, observer_order=1,
                 velocity_filter_hz=0.0, friction_adaptation_s=0.0):
        self.hold = bool(hold)
        self.inertia_weighted = bool(inertia_weighted)
        if not (math.isfinite(observer_hz) and observer_hz >= 0):
            raise ValueError(f'observer_hz must be >= 0 (observer_hz: {observer_hz})')
        if isinstance(observer_delay, bool) or int(observer_delay) != observer_delay \
                or observer_delay < 0:
            raise ValueError(f'observer_delay must be an integer >= 0 '
                             f'(observer_delay: {observer_delay})')
        if observer_order not in (1, 2) or isinstance(observer_order, bool):
            raise ValueError(f'observer_order must be 1 or 2 (observer_order: {observer_order})')
        if not (math.isfinite(friction_adaptation_s) and friction_adaptation_s >= 0):
            raise ValueError(f'friction_adaptation_s must be >= 0 '
                             f'(friction_adaptation_s: {friction_adaptation_s})')
        if friction_adaptation_s > 0 and not (observer_hz > 0 and friction is not None):
            raise ValueError(f'friction_adaptation_s needs the observer and the friction '
                             f'feed-forward (friction_adaptation_s: {friction_adaptation_s}, '
                             f'observer_hz: {observer_hz}, friction: {friction})')
        self.observer_hz = float(observer_hz)
        self.observer_delay = int(observer_delay)
        self.observer_order = int(observer_order)
        self.friction_adaptation_s = float(friction_adaptation_s)
        self.velocity_filter_hz = velocity_cutoffs(velocity_filter_hz, N_JOINTS)
        self._obs_gain = 2.0 * math.pi * self.observer_hz
        self.observer = np.zeros((observer_rows(self.observer_delay), N_JOINTS))
        self.kp, self.ki, self.kv = (gain_array(name, value) for name, value in
                                     (('kp', kp), ('ki', ki), ('kv', kv)))
        self.effort_limit = gain_array('effort_limit', effort_limit)
        self.dt = float(dt)
        self.friction = friction
        self._fric = (friction.as_tuple() if isinstance(friction, FrictionModel)
                      else (np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.ones(N_JOINTS),
                            np.zeros(N_JOINTS)))
        self.out = np.zeros((5, N_JOINTS))
        self.integral = np.zeros(N_JOINTS)
        self.span = np.array(self._span_over(self.dt))
        self._nominal = self.span.copy()
        self.velocity_alpha = velocity_gains(self.velocity_filter_hz, self.dt)
        self._nominal_velocity_alpha = self.velocity_alpha.copy()
        self._stretched = False
        self._t_last = None
        self._obs_alpha = float(self.span[SPAN_OBS])
        t_brk, t_c, w_brk, f = self._fric
        # what controller_kernel takes, for compiled loops that step this controller without
        # a Python call; the arrays are this controller's, updated in place
        self.args = _new_controller_args(self.inertia_weighted, self.kp, self.ki, self.kv,
                                         self.effort_limit, self.span, self.velocity_alpha,
                                         self.friction is not None, t_brk, t_c, w_brk, f,
                                         self.integral, self.out, self._obs_gain,
                                         self.observer_delay, self.observer_order,
                                         self.observer)

    @classmethod
    def build(cls, row, p, friction, model):
        """The JointController of a laws.Law row from the joint_controller parameters p: its
        gains, with tau_f (friction) where the row and p['friction_feedforward'] ask for
        it, inertia-weighted and with the observer where the row says so."""
        kp, ki, kv = row.pid_gains(p)
        use_ff = row.friction_feedforward and p['friction_feedforward']
        extra = {}
        if row.observer:
            extra = dict(observer_hz=p['observer_hz'],
                         observer_delay=p['observer_delay_periods'],
                         observer_order=p['observer_order'],
                         velocity_filter_hz=p['velocity_filter_hz'],
                         friction_adaptation_s=p['friction_adaptation_s'] if use_ff else 0.0)
        return cls(kp, ki, kv, p['effort_limit'], p['base_period_s'],
                   friction=friction if use_ff else None, inertia_weighted=row.weighted,
                   **extra)

    @classmethod
    def needs_mass_for(cls, row):
        return row.weighted or row.observer

    @classmethod
    def sampled_loop(cls, row, p):
        """The PID's loop (weighted by the model's mass matrix where the row is), or with the
        observer the PD and observer's loop, from the joint_controller parameters p."""
        kp, ki, kv = row.pid_gains(p)
        if row.observer:
            return ObserverLoop(kp, kv, p['observer_hz'], p['observer_delay_periods'],
                                row.gains, p['observer_order'])
        return PidLoop(kp, ki, kv, 'model' if row.weighted else 'none', row.gains)

    @property
    def kernel_args(self):
        """The ControllerArgs that controller_kernel steps (JointLaw.kernel_args)."""
        return self.args

    def figures(self):
        return {'observer_hz': self.observer_hz if self.observer_hz > 0 else None,
                'learnt_friction_scale': (self.friction_scale.round(4).tolist()
                                          if self.friction_adaptation_s else None)}

    def _span_over(self, h):
        """The span row for states h s apart (ControllerArgs.span)."""
        adapt = self.friction_adaptation_s
        return (h, 1.0 - math.exp(-self._obs_gain * h),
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
                self._restore_span()
            return
        self.span[:] = self._span_over(h)
        if self._nominal_velocity_alpha.any():
            self.velocity_alpha[:] = velocity_gains(self.velocity_filter_hz, h)
        self._stretched = True

    def _restore_span(self):
        self.span[:] = self._nominal
        self.velocity_alpha[:] = self._nominal_velocity_alpha
        self._stretched = False

    def reset(self):
        self.integral[:] = 0.0
        self.observer[:] = 0.0
        self._t_last = None
        self._restore_span()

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
        return 1.0 + self.observer[SCALE]

    @property
    def disturbance_estimate(self):
        """The observer's latest estimate (7,): rad/s^2 for an inertia-weighted PID, else
        N m (zero without an observer)."""
        return self.observer[DHAT]

    def set_gains(self, kp=None, ki=None, kv=None):
        """Run-time gain change (validated), in place (the kernels hold the arrays); the
        integral state is kept."""
        for name, value in (('kp', kp), ('ki', ki), ('kv', kv)):
            if value is not None:
                getattr(self, name)[:] = gain_array(name, value)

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
