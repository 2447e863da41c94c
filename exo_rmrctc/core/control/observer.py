"""The disturbance observer of rmrctc-observer and the friction learning it feeds, as
kernels on a JointController's ControllerArgs (core/control/joint.py).

The observer estimates what the plant does beyond what the model and the commands explain,
from the measured velocity error (plant - model), and the joint controller subtracts it from
its PD's command; it is matched to the sampled loop (the command delay it assumes, the
sensor's velocity estimate), or the loop it closes goes unstable (docs/gains.md). tau_f's
scale per joint is learnt from its estimate. Not in Eq 54; docs/results.md measures both.
"""
from numba import njit
import numpy as np

from exo_rmrctc.core.model import rigid_body

__all__ = ['observe', 'adapt_friction', 'remember_command', 'observer_rows', 'DHAT', 'SCALE',
           'SPAN_H', 'SPAN_OBS', 'SPAN_ADAPT', 'SPAN_HP', 'FRICTION_HIGHPASS_HZ']

# the rows of ControllerArgs.span: s since the last state, and the observer's and the
# friction learning's update gains and high-pass factor over that time (the velocity
# estimate's, one per joint, are ControllerArgs.vel_alpha)
SPAN_H, SPAN_OBS, SPAN_ADAPT, SPAN_HP = range(4)

# Rows of a JointController's observer state: the estimate, the first stage of a second-order
# Q filter, the previous velocity error, the filtered applied command, the model's velocity
# as the sensor sees it and its previous position, whether the observer has started, the
# friction feed-forward's learnt scale less 1, tau_f and the estimate as torque before and
# after the friction learning's high-pass, then the commands of the last periods, newest
# first.
(_DHAT, _D1, _X_PREV, _APPLIED, _MODEL_V, _MODEL_Q, _STARTED, _SCALE, _F_PREV, _F_HP, _W_PREV,
 _W_HP, _HISTORY) = range(13)
# the two a JointController reports: the estimate, and the learnt scale of tau_f less 1
DHAT, SCALE = _DHAT, _SCALE
# the learnt friction scale stays within [0, _MOST_SCALE] of the friction model's torques
_MOST_SCALE = 3.0
# Hz: the friction learning high-passes tau_f and the estimate here, far above the protocol's
# 0.25 Hz, so that the slow residuals of gravity and inertia, which follow the pose and the
# acceleration, do not pass for friction, and below the steps at each reversal, which are
# friction's (0.5 and 3 Hz were measured worse on the grid)
FRICTION_HIGHPASS_HZ = 1.0


@njit(cache=True)
def observe(qd_p, mass, u, c):
    """The disturbance observer, in place on the PID's command u (rows 1-2 of c.out hold
    the model's motion now). r is what the plant did beyond what the model and the commands
    explain, r = Mo (x_k - x_k-1) / h - applied, with x the measured velocity error (plant
    - model) and Mo the identity for an inertia-weighted PID (u an acceleration), M_hat for
    Eq 54's (u a torque); the estimate is r through Q, c.obs_order first-order low-passes of
    bandwidth c.obs_gain in series, and u becomes u - estimate. A second-order Q passes the
    same disturbance below its bandwidth and falls twice as fast above it, where r is mostly
    the encoder's quantization differentiated twice (core/tuning/noise.py).

    Matched to the sampled loop, or the loop it closes goes unstable (docs/gains.md): the
    command that acted over the last period was computed c.obs_delay periods before it, and
    with a sensor that estimates velocity from positions (c.vel_alpha > 0: a backward
    difference through a low-pass of that update gain per joint) x is that estimate's, the model's
    velocity is taken through the same estimator, and the held commands go through the same
    filter, averaged over the two periods its backward difference spans."""
    s, out, h = c.obs_state, c.out, c.span[SPAN_H]
    n, d = u.shape[0], c.obs_delay
    if s[_STARTED, 0] == 0.0:
        for j in range(n):
            s[_MODEL_V, j] = out[2, j]
            s[_MODEL_Q, j] = out[1, j]
            s[_X_PREV, j] = qd_p[j] - out[2, j]
        s[_STARTED, 0] = 1.0
    dx = np.empty(n)
    for j in range(n):
        a_v = c.vel_alpha[j]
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
        a_q = c.span[SPAN_OBS]
        if c.obs_order == 2:
            s[_D1, j] += a_q * (r - s[_APPLIED, j] - s[_D1, j])
            s[_DHAT, j] += a_q * (s[_D1, j] - s[_DHAT, j])
        else:
            s[_DHAT, j] += a_q * (r - s[_APPLIED, j] - s[_DHAT, j])
        u[j] -= s[_DHAT, j]


@njit(cache=True)
def adapt_friction(mass, c):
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
        s[_F_HP, j] = c.span[SPAN_HP] * (s[_F_HP, j] + f - s[_F_PREV, j])
        s[_W_HP, j] = c.span[SPAN_HP] * (s[_W_HP, j] + w - s[_W_PREV, j])
        s[_F_PREV, j] = f
        s[_W_PREV, j] = w
        fh, wh = s[_F_HP, j], s[_W_HP, j]
        if t_c > 0.0:
            scale = 1.0 + s[_SCALE, j] - c.span[SPAN_ADAPT] * wh * fh / (fh * fh + t_c * t_c)
            s[_SCALE, j] = min(max(scale, 0.0), _MOST_SCALE) - 1.0
        out[3, j] = f * (1.0 + s[_SCALE, j])


@njit(cache=True)
def remember_command(mass, tau_m, u, c):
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
    if not c.weighted:
        s[_HISTORY] = beyond
    elif not rigid_body.cholesky_solve(mass, beyond, s[_HISTORY]):
        # M_hat is a mass matrix, positive definite at every pose; should a sample carry
        # one that is not, the history keeps the torque rather than a failed solve
        s[_HISTORY] = beyond


def observer_rows(delay):
    """Rows of an observer's state (ControllerArgs.obs_state) that assumes delay periods: its
    own, then the commands of delay + 2 periods that observe() and remember_command() read."""
    return _HISTORY + int(delay) + 2

