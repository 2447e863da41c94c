"""The sampled loops in discrete time, and their stability over a workspace (docs/gains.md);
core/tuning/design.py designs gains against these checks.

The paper argues stability in continuous time (Tables 3-4: any positive gains). The loops
actually run sampled, with the torque held over each period (zero-order hold) and, in real-time
operation, some samples of delay between the measurement and the command taking effect.
Here each loop is written as the exact discrete closed loop it is:

* Loop 2 (PID of Eq 54 at the base rate) on one joint seen as an inertia J (the diagonal of
  M(q), over a range [J_min, J_max] across the workspace and subjects): states (position error,
  velocity error, integral[, held commands]), the integral as the controller updates it.
* Loop 2 for all joints at once on M(q) at each pose (coupled_closed_loop): per-joint
  stability does not imply it, and the shipped gains are designed for it (design_coupled).
* Loop 1 (the reference model at the model rate): the model's error dynamics under its
  constant-acceleration update, ``e+ = e + h e_dot + a h^2 / 2``, ``e_dot+ = e_dot + a h``,
  ``a = -Kp e - Kv e_dot``.
* CTC at the base rate: after exact linearisation the same double integrator with J = 1.

A design is *stable* for a case when every closed-loop pole has |z| < 1. The robust check
asks for stability with every gain multiplied by anything in [1/2, 2] (a gain margin of 2,
which also covers a factor-2 error in J), at J_min and J_max, with and without the delay.
"""
from dataclasses import dataclass
import math

import numpy as np

from exo_rmrctc.core.discrete import velocity_gain_matrix
from exo_rmrctc.core.tuning import progress

__all__ = ['pid_closed_loop', 'model_closed_loop', 'spectral_radius', 'bisect', 'JointReport',
           'analyse_pid', 'analyse_pd', 'analyse_model', 'coupled_closed_loop',
           'coupled_worst', 'coupled_check', 'CoupledReport', 'GAIN_MARGIN', 'DESIGN_DELAY',
           'REALTIME_DELAY', 'OBSERVER_DELAY', 'OBSERVER_MARGIN', 'observer_args',
           'ctc_closed_loop']

GAIN_MARGIN = 2.0
# Worst command delay (base periods) the base-rate loops must tolerate: 0 for the shipped
# defaults (offline and lockstep, where the command computed from the state at step k acts over
# step k exactly); REALTIME_DELAY for config/realtime.yaml, since real-time runs of the graph
# on the 2-core target see commands a few ms late.
DESIGN_DELAY = 0
REALTIME_DELAY = 4
# The observer's loop (rmrctc-observer) is designed and checked for commands 0..this many base
# periods late: the realistic set's one period, and the host's own on top in real time.
OBSERVER_DELAY = 3
# Its bandwidth is designed as the largest stable over the workspace divided by this.
OBSERVER_MARGIN = 2.0


def pid_closed_loop(kp, ki, kv, inertia, h, delay, velocity_alpha=None):
    """Closed-loop matrix of the sampled PID on an inertia, the command taking effect `delay`
    periods after the state it was computed from (0: within the same period)."""
    return coupled_closed_loop([kp], [ki], [kv], [[1.0 / float(inertia)]], h, delay,
                               velocity_alpha)


def coupled_closed_loop(kp, ki, kv, inverse_inertia, h, delay, velocity_alpha=None,
                        observer=None):
    """Closed-loop matrix of n decentralised sampled PIDs on a coupled plant, linearised at one
    pose: the loop every joint controller runs at once.

    inverse_inertia : (n, n), the plant's acceleration per unit command: M^-1 for Eq 54's
        torque PID, M^-1 M_hat for an inertia-weighted PID, whose command is an acceleration.
    States, each a block of n: position error p, velocity w, integral z (before this step),
    with a velocity estimate also the previous position error and the previous estimate, with
    an observer its state, then the commands computed 1..delay steps ago;
    u = Kp e + Ki (z + h e) + Kv e_dot with e = -p, and the oldest command c drives
    p+ = p + h w + h^2/2 B c, w+ = w + h B c (B = inverse_inertia).
    velocity_alpha : None, the velocity is measured exactly (e_dot = -w); else the PID's
        e_dot is the estimate of core.plants.sensors.Encoder with this filter gain a (one
        for every joint, or one per joint):
        v = (1 - a) v_prev + a (p - p_prev) / h.
    observer : None, or the disturbance observer of core/control/observer.py as (alpha, Mo,
        D[, order]): its filter's update gain per period alpha, its mass Mo (n, n) in command
        units (M_hat for the torque PID, the identity for the inertia-weighted one), the
        delay D it assumes and the order of its Q filter (1 by default). With x the measured
        velocity error (the PID's -e_dot) and c_j the command computed at step j:
        r = Mo (x - x_prev) / h - f, f the applied command as the observer sees it (exact
        velocity: c_k-1-D; estimated: the estimate's filter on the mean of c_k-1-D and
        c_k-2-D), d+ = (1 - alpha) d + alpha r (of order 2: d1+ = (1 - alpha) d1 + alpha r,
        d+ = (1 - alpha) d + alpha d1+) and c = u - d+. Its blocks: [x_prev
        with exact velocity,] f, [d1,] d, c_k-1 .. c_k-2-D.
    One joint (n = 1, M^-1 = 1/J) is pid_closed_loop.
    """
    d = int(delay)
    if d < 0:
        raise ValueError(f'delay must be >= 0 samples (delay: {delay})')
    kp, ki, kv = (np.asarray(x, dtype=float) for x in (kp, ki, kv))
    m_inv = np.atleast_2d(np.asarray(inverse_inertia, dtype=float))
    n = kp.size
    filtered = velocity_alpha is not None
    blocks = 5 if filtered else 3               # p, w, z[, p_prev, v_prev]
    if observer is not None:
        blocks += (0 if filtered else 1) + 1 + _order(observer) + int(observer[2]) + 2
    state = blocks * n
    a = np.zeros(((blocks + d) * n, (blocks + d) * n))
    x_row = _measured_velocity_error(a, n, h, velocity_alpha, state)
    u_row = np.zeros((n, state))
    u_row[:, :n] = -np.diag(kp + ki * h)
    u_row[:, 2 * n:3 * n] = np.diag(ki)
    u_row -= np.diag(kv) @ x_row
    c_row = u_row if observer is None else _observer_blocks(a, n, h, velocity_alpha, observer,
                                                            x_row, u_row, state)
    return _command_acts(a, n, h, m_inv, c_row, d, blocks)


def _measured_velocity_error(a, n, h, velocity_alpha, state):
    """The plant's and integral's rows of a (p, w, z and, with a velocity estimate, p_prev
    and v_prev), and the row of the measured velocity error, the PID's -e_dot."""
    eye = np.eye(n)
    x_row = np.zeros((n, state))
    if velocity_alpha is not None:
        a_v = velocity_gain_matrix(velocity_alpha, n)
        x_row[:, :n] = a_v / h
        x_row[:, 3 * n:4 * n] = -a_v / h
        x_row[:, 4 * n:5 * n] = eye - a_v
    else:
        x_row[:, n:2 * n] = eye
    a[:n, :n] = eye
    a[:n, n:2 * n] = h * eye
    a[n:2 * n, n:2 * n] = eye
    a[2 * n:3 * n, :n] = -h * eye
    a[2 * n:3 * n, 2 * n:3 * n] = eye
    if velocity_alpha is not None:
        a[3 * n:4 * n, :n] = eye                                   # p_prev+ = p
        a[4 * n:5 * n, :state] = x_row                             # v_prev+ = the estimate
    return x_row


def _observer_blocks(a, n, h, velocity_alpha, observer, x_row, u_row, state):
    """The observer's rows of a ([x_prev,] f, d (with a second-order Q its first stage d1
    before it) and the command history, as coupled_closed_loop describes them); returns the
    row of the command, u - d+."""
    obs_alpha, mo, obs_delay = observer[:3]
    obs_delay, order, alpha = int(obs_delay), _order(observer), float(obs_alpha)
    eye = np.eye(n)
    filtered = velocity_alpha is not None
    obs = 5 if filtered else 3                  # the observer's first block
    first = obs if filtered else obs + 1        # f, [d1,] d, then the command history
    est = first + order                         # d, the estimate subtracted from u
    hist = est + 1

    def block(i):
        return slice(i * n, (i + 1) * n)

    x_prev = np.zeros((n, state))
    x_prev[:, block(4 if filtered else obs)] = eye
    f_row = np.zeros((n, state))
    if filtered:
        a_v = velocity_gain_matrix(velocity_alpha, n)
        f_row[:, block(first)] = eye - a_v
        f_row[:, block(hist + obs_delay)] = 0.5 * a_v
        f_row[:, block(hist + obs_delay + 1)] += 0.5 * a_v
    else:
        f_row[:, block(hist + obs_delay)] = eye
        a[block(obs), :state] = x_row                              # x_prev+ = x
    r_row = np.atleast_2d(np.asarray(mo, dtype=float)) @ (x_row - x_prev) / h - f_row
    # each stage of Q: stage+ = (1 - alpha) stage + alpha (its input, the one before's new
    # value); the first stage's input is r
    d_row = r_row
    for stage in range(first + 1, est + 1):
        d_row = alpha * d_row
        d_row[:, block(stage)] += (1.0 - alpha) * eye
        a[block(stage), :state] = d_row
    c_row = u_row - d_row
    a[block(first), :state] = f_row
    a[block(hist), :state] = c_row
    for i in range(1, obs_delay + 2):
        a[block(hist + i), block(hist + i - 1)] = eye
    return c_row


def _command_acts(a, n, h, m_inv, c_row, d, blocks):
    """a with the command c_row driving the plant: within the period (d = 0), or d periods
    later through the held commands, which age by one period per step."""
    state = blocks * n
    if d == 0:
        a[:n, :state] += (0.5 * h * h) * m_inv @ c_row
        a[n:2 * n, :state] += h * m_inv @ c_row
        return a
    size = a.shape[0]
    eye = np.eye(n)
    a[:n, size - n:] = (0.5 * h * h) * m_inv    # the oldest held command acts over this period
    a[n:2 * n, size - n:] = h * m_inv
    a[state:state + n, :state] = c_row           # the command computed now ...
    for i in range(blocks + 1, blocks + d):      # ... ages by one period per step
        a[i * n:(i + 1) * n, (i - 1) * n:i * n] = eye
    return a


def model_closed_loop(kp, kv, h, delay=0):
    """Error dynamics of the reference model (loop 1) or of CTC per period h, the computed
    acceleration taking effect `delay` periods late."""
    d = int(delay)
    if d < 0:
        raise ValueError(f'delay must be >= 0 samples (delay: {delay})')
    if d == 0:
        return np.array([[1.0 - 0.5 * h * h * kp, h - 0.5 * h * h * kv],
                         [-h * kp, 1.0 - h * kv]])
    n = 2 + d
    a = np.zeros((n, n))
    a[0, :2] = [1.0, h]
    a[1, :2] = [0.0, 1.0]
    a[0, n - 1] = 0.5 * h * h
    a[1, n - 1] = h
    a[2, :2] = [-kp, -kv]
    for i in range(3, n):
        a[i, i - 1] = 1.0
    return a


def spectral_radius(a):
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def bisect(stable_at, lo=0.1, hi=5000.0, iterations=40):
    if not stable_at(lo):
        raise ValueError(f'no stable design even at omega = {lo} rad/s')
    if stable_at(hi):
        return hi
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable_at(mid) else (lo, mid)
    return lo


@dataclass
class CoupledReport:
    """Worst closed-loop pole of the coupled loops over a set of poses, gain factors and
    delays: |z|, where it occurs, and the mode (|position part| per joint, largest 1)."""

    radius: float
    pose: int
    factor: float
    delay: int
    mode: np.ndarray
    frequency: float     # rad/s of the worst pole

    @property
    def stable(self):
        return self.radius < 1.0


def coupled_worst(kp, ki, kv, inverse_inertias, h, delays, factors=None, poses=None,
                  first_unstable=False, nominal=(), velocity_alpha=None, observer=None,
                  label=''):
    """CoupledReport of the worst pole of coupled_closed_loop over inverse_inertias (the
    indices in `poses`, all by default) x gain factors (1/GAIN_MARGIN, 1, GAIN_MARGIN; only 1
    for the indices in `nominal`) x delays; with first_unstable, the first unstable case
    found. observer : as coupled_closed_loop's. With ki zero the integral is a mode of its own
    at z = 1 that no other state sees; it is left out of the radius. label : the sweep's name
    in the progress reported (core/tuning/progress.py), pose by pose; '' reports none."""
    factors = (1.0 / GAIN_MARGIN, 1.0, GAIN_MARGIN) if factors is None else factors
    nominal = set(nominal)
    kp, ki, kv = (np.asarray(x, dtype=float) for x in (kp, ki, kv))
    n = kp.size
    worst = None
    cases = range(len(inverse_inertias)) if poses is None else poses
    advance = progress.task(label, len(cases)) if label else None
    for done, i in enumerate(cases, 1):
        for k in (1.0,) if i in nominal else factors:
            for d in delays:
                a = coupled_closed_loop(k * kp, k * ki, k * kv, inverse_inertias[i], h, d,
                                        velocity_alpha, observer)
                if not np.any(ki):
                    a = _without_integral(a, n)
                # eigenvalues alone for the sweep: the eigenvectors, which cost as much
                # again, only for a new worst case
                r = float(np.max(np.abs(np.linalg.eigvals(a))))
                if worst is None or r > worst.radius:
                    z, v = np.linalg.eig(a)
                    j = int(np.argmax(np.abs(z)))
                    r = float(abs(z[j]))
                    mode = np.abs(v[:n, j])
                    mode = mode / mode.max() if mode.max() > 0 else mode
                    worst = CoupledReport(r, i, k, d, mode, abs(float(np.angle(z[j]))) / h)
                    if first_unstable and r >= 1.0:
                        return worst
        if advance is not None:
            advance(done)
    return worst


def _without_integral(a, n):
    """The closed loop without its integral block (states 2n..3n), which a PD's commands
    never read: it only integrates the error, at z = 1."""
    keep = np.r_[0:2 * n, 3 * n:a.shape[0]]
    return a[np.ix_(keep, keep)]


@dataclass
class JointReport:
    """Discrete stability of one joint's loop: worst |z| per case and the gain margin."""

    joint: str
    gains: tuple
    cases: dict          # label -> spectral radius
    gain_margin: float   # largest k with the loop stable for all gains x [1, k] (worst case)
    lower_margin: float  # smallest k with the loop stable for all gains x [k, 1]

    @property
    def stable(self):
        return all(r < 1.0 for r in self.cases.values())


def _margins(stable_k):
    """Gain margins by bisection on a gain multiplier k (stable_k(1) decides the nominal)."""
    if not stable_k(1.0):
        return 0.0, math.inf
    hi = 1.0
    while hi < 1e6 and stable_k(hi * 2):
        hi *= 2
    upper = hi * 2 if hi >= 1e6 else bisect(stable_k, lo=hi, hi=hi * 2)
    lo = 1.0
    while lo > 1e-6 and stable_k(lo / 2):
        lo /= 2
    if lo <= 1e-6:
        lower = 0.0
    else:
        a, b = lo / 2, lo
        for _ in range(60):
            mid = math.sqrt(a * b)
            a, b = (a, mid) if stable_k(mid) else (mid, b)
        lower = b
    return upper, lower


def analyse_pid(joint, kp, ki, kv, j_min, j_max, h, delay=DESIGN_DELAY, velocity_alpha=None):
    """JointReport of one joint's sampled PID on inertias j_min and j_max, delays 0..delay.
    With ki zero (a PD) the integral is a mode of its own at z = 1 that no other state sees;
    it is left out of the radius, as coupled_worst leaves it out."""
    def radius(k, jj, d):
        a = pid_closed_loop(k * kp, k * ki, k * kv, jj, h, d, velocity_alpha)
        return spectral_radius(a if ki else _without_integral(a, 1))

    cases = {f'{label} delay {d}': radius(1.0, jj, d)
             for label, jj in (('J_min', j_min), ('J_max', j_max)) for d in range(delay + 1)}

    def stable_k(k):
        return all(radius(k, jj, d) < 1.0 for jj in (j_min, j_max) for d in range(delay + 1))
    upper, lower = _margins(stable_k)
    return JointReport(joint, (kp, ki, kv), cases, upper, lower)


def ctc_closed_loop(kp, kv, h, delay=0, velocity_alpha=None):
    """CTC's error dynamics per period h: a PD on a unit double integrator after exact
    linearisation, the computed acceleration `delay` periods late, its velocity measured
    exactly (model_closed_loop) or estimated through the encoder's filter (gain
    velocity_alpha), as the PID's is."""
    if velocity_alpha is None:
        return model_closed_loop(kp, kv, h, delay)
    return _without_integral(pid_closed_loop(kp, 0.0, kv, 1.0, h, delay, velocity_alpha), 1)


def analyse_pd(joint, kp, kv, h, delays=tuple(range(5)), velocity_alpha=None):
    cases = {f'delay {d}': spectral_radius(ctc_closed_loop(kp, kv, h, d, velocity_alpha))
             for d in delays}

    def stable_k(k):
        return all(spectral_radius(ctc_closed_loop(k * kp, k * kv, h, d, velocity_alpha)) < 1.0
                   for d in delays)
    upper, lower = _margins(stable_k)
    return JointReport(joint, (kp, kv), cases, upper, lower)


def analyse_model(joint, kp, kv, h):
    return analyse_pd(joint, kp, kv, h, delays=(0,))


def coupled_check(kp, ki, kv, workspace, h, delay=DESIGN_DELAY, velocity_alpha=None):
    """CoupledReport of the joint controllers' coupled loop over the workspace, gains x
    [1/GAIN_MARGIN, GAIN_MARGIN] (nominal only on workspace.nominal) and delays 0..delay."""
    return coupled_worst(kp, ki, kv, workspace.inverse, h, range(int(delay) + 1),
                         nominal=workspace.nominal, velocity_alpha=velocity_alpha,
                         label='the coupled loop')


def observer_args(observer_hz, h, observer_delay, order=1):
    """coupled_closed_loop's observer for an inertia-weighted PD's observer of observer_hz
    Hz assuming observer_delay periods (Mo the identity: its command is an acceleration),
    its Q filter of that order (first-order low-passes of that bandwidth in series)."""
    return (1.0 - math.exp(-2.0 * math.pi * observer_hz * h), np.eye(7), int(observer_delay),
            int(order))


def _order(observer):
    """The order of an observer's Q filter (observer_args; 1 where the tuple has none)."""
    return int(observer[3]) if len(observer) > 3 else 1

